# cmake -DSPV=<file.spv> -DOUT=<file.cpp> -DNAME=<symbol> -P EmbedSpirv.cmake
# Writes the SPIR-V words of SPV as a C++ array, so the binaries carry their shaders.
file(READ "${SPV}" hex HEX)
string(LENGTH "${hex}" hex_len)
math(EXPR rem "${hex_len} % 8")
if(hex_len EQUAL 0 OR NOT rem EQUAL 0)
  message(FATAL_ERROR "EmbedSpirv: ${SPV} is not a whole number of 32-bit words")
endif()
# SPIR-V words are little-endian on every host we build for: bytes b0 b1 b2 b3 -> 0xb3b2b1b0.
string(REGEX REPLACE "(..)(..)(..)(..)" "0x\\4\\3\\2\\1u," words "${hex}")
string(REGEX REPLACE "((0x........u,){8})" "\\1\n  " words "${words}")
math(EXPR word_count "${hex_len} / 8")
file(WRITE "${OUT}.tmp"
"// Generated from ${SPV} by cmake/EmbedSpirv.cmake. Do not edit.
#include <cstddef>
#include <cstdint>
namespace posecast::vk::spirv {
extern const std::uint32_t ${NAME}[];
extern const std::size_t ${NAME}_words;
const std::uint32_t ${NAME}[] = {
  ${words}
};
const std::size_t ${NAME}_words = ${word_count};
}  // namespace posecast::vk::spirv
")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUT}.tmp")
