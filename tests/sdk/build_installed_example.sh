#!/bin/sh
# Installs the client SDK component of a build tree into a fresh prefix, then configures and
# builds the standalone example against it with find_package(posecast_client), as an outside
# project would, and runs it (--help).
# usage: build_installed_example.sh <cmake> <build dir> <example source> <work dir> <generator> [make program]
set -eu
cmake="$1"; build="$2"; example="$3"; work="$4"; generator="$5"; make_program="${6:-}"
rm -rf "$work"
mkdir -p "$work"
"$cmake" --install "$build" --prefix "$work/prefix" --component posecast_sdk
for f in include/posecast/client/client.h include/posecast/codec/codec.h include/posecast/v1/stream.pb.h \
         lib/cmake/posecast_client/posecast_clientConfig.cmake share/posecast/shaders/skinning.vert; do
  [ -f "$work/prefix/$f" ] || { echo "missing in the install: $f"; exit 1; }
done
set -- -S "$example" -B "$work/build" -G "$generator" -DCMAKE_PREFIX_PATH="$work/prefix" -DCMAKE_BUILD_TYPE=Release
[ -n "$make_program" ] && set -- "$@" -DCMAKE_MAKE_PROGRAM="$make_program"
"$cmake" "$@"
"$cmake" --build "$work/build" -j 2
"$work/build/print_poses" --help
