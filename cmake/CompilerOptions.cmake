# Warnings, floating-point rules and sanitizers shared by every posecast target.
add_library(posecast_options INTERFACE)
target_compile_options(posecast_options INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
  # D1: CPU and GPU evaluate the same fp32 expressions in the same order; no FMA contraction,
  # no fast-math, no excess precision.
  -ffp-contract=off -fno-fast-math -msse2 -mfpmath=sse)
if(POSECAST_WERROR)
  target_compile_options(posecast_options INTERFACE -Werror)
endif()
if(POSECAST_SANITIZE)
  target_compile_options(posecast_options INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(posecast_options INTERFACE -fsanitize=address,undefined)
endif()
