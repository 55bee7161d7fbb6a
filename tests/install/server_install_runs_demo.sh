#!/bin/sh
# Installs the server component of a build tree into a fresh prefix and runs the installed
# posecastd on its demo: it must find the Fox under <prefix>/share/posecast (not the source
# tree), serve, and stop with status 0 on SIGTERM.
# usage: server_install_runs_demo.sh <cmake> <build dir> <work dir>
set -eu
cmake="$1"; build="$2"; work="$3"
rm -rf "$work"
mkdir -p "$work"
"$cmake" --install "$build" --prefix "$work/prefix" --component posecast_server
for f in bin/posecastd bin/posecast share/posecast/assets/fox/rig.json share/posecast/assets/fox/Fox.gltf \
         share/posecast/deploy/posecastd.yaml share/posecast/deploy/systemd/posecastd.service; do
  [ -f "$work/prefix/$f" ] || { echo "missing in the install: $f"; exit 1; }
done
"$work/prefix/bin/posecastd" --config "$work/prefix/share/posecast/deploy/posecastd.yaml" --listen 127.0.0.1:0 \
  --demo 3 > "$work/out.txt" 2>&1 &
pid=$!
i=0
until grep -q "listening on" "$work/out.txt" 2>/dev/null; do
  i=$((i + 1))
  if [ "$i" -gt 100 ] || ! kill -0 "$pid" 2>/dev/null; then cat "$work/out.txt"; echo "posecastd did not start"; exit 1; fi
  sleep 0.1
done
cat "$work/out.txt"
grep -qF "demo: 3 units of $work/prefix/share/posecast/assets/fox/rig.json" "$work/out.txt" ||
  { echo "the installed posecastd did not use the installed Fox"; kill "$pid"; exit 1; }
kill -TERM "$pid"
status=0
wait "$pid" || status=$?
[ "$status" -eq 0 ] || { echo "posecastd exited with $status after SIGTERM"; exit 1; }
grep -q "posecastd: stopped" "$work/out.txt" || { echo "no clean stop"; exit 1; }
echo "installed posecastd ran its demo and stopped"
