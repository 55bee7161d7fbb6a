#include "core/base/diagnostics.h"

#include <algorithm>

namespace posecast {

std::string Diagnostic::to_string() const {
  std::string out;
  if (!file.empty()) out += file + ": ";
  if (!location.empty()) out += location + ": ";
  out += severity == Severity::kError ? "error: " : "warning: ";
  out += message;
  return out;
}

void Diagnostics::error(std::string file, std::string location, std::string message) {
  entries_.push_back({Diagnostic::Severity::kError, std::move(file), std::move(location), std::move(message)});
}

void Diagnostics::warning(std::string file, std::string location, std::string message) {
  entries_.push_back({Diagnostic::Severity::kWarning, std::move(file), std::move(location), std::move(message)});
}

void Diagnostics::append(const Diagnostics& other) {
  entries_.insert(entries_.end(), other.entries_.begin(), other.entries_.end());
}

std::size_t Diagnostics::error_count() const {
  return static_cast<std::size_t>(std::count_if(entries_.begin(), entries_.end(), [](const Diagnostic& d) {
    return d.severity == Diagnostic::Severity::kError;
  }));
}

std::size_t Diagnostics::warning_count() const { return entries_.size() - error_count(); }

std::string Diagnostics::to_string() const {
  std::string out;
  for (auto sev : {Diagnostic::Severity::kError, Diagnostic::Severity::kWarning}) {
    for (const auto& d : entries_) {
      if (d.severity != sev) continue;
      out += d.to_string();
      out += '\n';
    }
  }
  return out;
}

}  // namespace posecast
