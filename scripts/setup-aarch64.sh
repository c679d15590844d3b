#!/usr/bin/env bash
# Prepares what the aarch64 cross build needs: the cross compiler and qemu-user on the host
# (through scripts/setup.sh's package logic), and a Debian 12 arm64 sysroot holding flyvo's
# target -dev packages, made with mmdebstrap from the host's own apt sources.
#   scripts/setup-aarch64.sh [SYSROOT_DIR]     default: .cache/sysroot-aarch64
#   scripts/setup-aarch64.sh --host-only       only the host packages (apt), no sysroot
# Idempotent: a sysroot whose stamp matches the package list is reused as it is.
set -euo pipefail
cd "$(dirname "$0")/.."

host_only=false
if [[ ${1:-} == --host-only ]]; then
  host_only=true
  shift
fi
sysroot=${1:-.cache/sysroot-aarch64}
target_packages=(
  libc6-dev libstdc++-12-dev
  libeigen3-dev libyaml-cpp-dev libceres-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev
  libopencv-calib3d-dev libopencv-features2d-dev libopencv-video-dev libopencv-flann-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)

host_packages=(mmdebstrap qemu-user g++-aarch64-linux-gnu binutils-aarch64-linux-gnu file)
missing=()
for p in "${host_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup-aarch64: installing ${missing[*]}"
  sudo_cmd=()
  [[ $(id -u) -eq 0 ]] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

$host_only && exit 0

stamp="$sysroot/.flyvo-sysroot"
want="bookworm arm64 fixups-3 ${target_packages[*]}"
if [[ -f $stamp && $(cat "$stamp") == "$want" ]]; then
  echo "setup-aarch64: sysroot $sysroot is up to date"
  exit 0
fi

# The sysroot is built from the same archive the host uses.
sources=()
[[ -s /etc/apt/sources.list ]] && grep -q '^deb ' /etc/apt/sources.list && sources+=(/etc/apt/sources.list)
for f in /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list; do
  [[ -f $f ]] && sources+=("$f")
done
((${#sources[@]})) || { echo "setup-aarch64: no apt sources on this host" >&2; exit 1; }

rm -rf "$sysroot.tmp"
mkdir -p "$(dirname "$sysroot")"
include=$(IFS=,; echo "${target_packages[*]}")
echo "setup-aarch64: building arm64 sysroot in $sysroot (about a minute)"
mmdebstrap --quiet --variant=extract --arch=arm64 --include="$include" bookworm "$sysroot.tmp" "${sources[@]}"

# Fix-ups so a cross compiler can use the tree as --sysroot:
# 1. Absolute symlinks point into the host; make them relative to the sysroot.
while IFS= read -r -d '' link; do
  dest=$(readlink "$link")
  [[ $dest == /* ]] || continue
  rel=$(realpath -m --relative-to="$(dirname "$link")" "$sysroot.tmp$dest")
  ln -sfn "$rel" "$link"
done < <(find "$sysroot.tmp" -type l -print0)
# 2. The BLAS/LAPACK alternatives are made by maintainer scripts, which extract never runs: the
#    run-time names (.so.3) and the link-time names (.so, which Ceres' FindBLAS looks for).
multiarch="$sysroot.tmp/usr/lib/aarch64-linux-gnu"
for lib in blas lapack; do
  for suffix in so.3 so; do
    if [[ ! -e $multiarch/lib$lib.$suffix ]]; then
      # Debian keeps the implementation in a subfolder (blas/, lapack/, atlas/, openblas-pthread/).
      impl=$(find "$multiarch" -mindepth 2 -name "lib$lib.$suffix" 2>/dev/null | sort | head -1)
      [[ -n $impl ]] && ln -sfn "$(realpath --relative-to="$multiarch" "$impl")" "$multiarch/lib$lib.$suffix"
    fi
  done
done
# 3. Ceres' exported link interface names BLAS/LAPACK by absolute host-style paths; as bare
#    names the cross linker finds them inside --sysroot.
ceres_targets="$sysroot.tmp/usr/lib/aarch64-linux-gnu/cmake/Ceres/CeresTargets.cmake"
[[ -f $ceres_targets ]] && sed -i 's#/usr/lib/aarch64-linux-gnu/lib\([A-Za-z0-9_]*\)\.so\([;"]\)#\1\2#g' "$ceres_targets"
# 4. Merged /usr: the loader and libc look in /lib, the compiler in /usr/lib.
for d in lib bin sbin; do
  if [[ -d $sysroot.tmp/$d && ! -L $sysroot.tmp/$d ]]; then
    cp -a "$sysroot.tmp/$d/." "$sysroot.tmp/usr/$d/"
    rm -rf "${sysroot:?}.tmp/$d"
    ln -s "usr/$d" "$sysroot.tmp/$d"
  fi
done

echo "$want" > "$sysroot.tmp/.flyvo-sysroot"
rm -rf "$sysroot"
mv "$sysroot.tmp" "$sysroot"
du -sh "$sysroot"
