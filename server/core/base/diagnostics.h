// Diagnostics: errors and warnings collected by importers, validators and the baker.
// Every message names where the problem is (file + JSON path / glTF index / unit / parameter),
// so that a user can fix the input without a debugger. Loaders never apply partial results:
// they fill their output only when no error was recorded.
#pragma once

#include <string>
#include <vector>

namespace posecast {

struct Diagnostic {
  enum class Severity { kError, kWarning };
  Severity severity = Severity::kError;
  std::string file;      // the file at fault, as given by the caller ("" if not file-based)
  std::string location;  // JSON pointer ("/layers/0/states/2"), glTF index ("animations[1].channels[3]")...
  std::string message;   // what is wrong, in words

  // "file: location: message" (omitting empty parts).
  std::string to_string() const;
};

class Diagnostics {
 public:
  void error(std::string file, std::string location, std::string message);
  void warning(std::string file, std::string location, std::string message);
  void append(const Diagnostics& other);

  bool ok() const { return error_count() == 0; }
  std::size_t error_count() const;
  std::size_t warning_count() const;
  const std::vector<Diagnostic>& all() const { return entries_; }

  // All entries, one per line, errors first.
  std::string to_string() const;

 private:
  std::vector<Diagnostic> entries_;
};

}  // namespace posecast
