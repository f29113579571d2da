#!/usr/bin/env bash
# Prepares what `scripts/device-check.sh` needs on a GPU machine that cannot download anything:
# the release `detune` binary and the release integration-test binary (stripped, so both fit the
# transfer limit), and the Debian packages of the Vulkan and GL loaders in case the machine lacks them.
# Everything goes to .device/ (ignored by git); carry that folder to the machine.
#
#   bash scripts/device-bundle.sh        # here, once
#   bash scripts/device-check.sh         # there, with .device/ carried; results in $OUT
set -euo pipefail
cd "$(dirname "$0")/.."

bundle=.device
rm -rf "$bundle"
mkdir -p "$bundle/debs"
# The commit the binaries are built from, taken before the build (a commit made meanwhile is not
# in them); "-dirty" when the tree has changes the commit lacks.
commit=$(git rev-parse HEAD)
git diff --quiet HEAD -- || commit="$commit-dirty"

cargo build --release --bin detune
test_binary=$(cargo test --release --test integration --no-run --message-format=json 2>/dev/null \
  | python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "integration":
        print(m["executable"])')
strip -o "$bundle/detune" target/release/detune
strip -o "$bundle/integration" "$test_binary"
echo "$commit" > "$bundle/commit"

# The Vulkan loader, the GL vendor-neutral dispatch libraries and the two X libraries: the NVIDIA
# driver brings its Vulkan ICD (libGLX_nvidia.so.0), which links libGLdispatch.so.0 (libglvnd0)
# and, in many driver releases, libX11.so.6 and libXext.so.6 (with libX11's own needs), which a
# machine with the driver's files mounted but no GL or X stack lacks: the loader then skips the
# ICD and finds no GPU. device-check.sh unpacks only those whose libraries are missing.
lists=$(mktemp -d)
mkdir -p "$lists/partial"
apt_opts=(-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 "-oDir::State::Lists=$lists")
loaders=(libvulkan1 libglvnd0 libglx0 libegl1 libgl1 libopengl0 libgles2
         libx11-6 libxext6 libxcb1 libxau6 libxdmcp6 libbsd0 libmd0)
if apt-get "${apt_opts[@]}" update -qq && (cd "$bundle/debs" && apt-get "${apt_opts[@]}" download "${loaders[@]}"); then
  :
else
  echo "note: could not download ${loaders[*]}; the check then relies on the machine's loaders" >&2
fi
rm -rf "$lists"

du -sh "$bundle"/* | sed 's/^/bundle: /'
