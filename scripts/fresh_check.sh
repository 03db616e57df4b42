#!/usr/bin/env bash
# ./run fresh-check: the README's two commands on a fresh Debian machine. Builds a minimal root of this machine's
# Debian release with debootstrap (cached as a tarball; every run unpacks a pristine copy), clones the repository
# at HEAD into it and runs `./run demo` then `./run test` there in a chroot, timing each step. Exits non-zero if
# any step fails. Needs root (mount, chroot); re-runs itself with sudo otherwise.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: ./run fresh-check [OPTIONS]

Runs the README's `./run demo` and `./run test` in a chroot made from a minimal debootstrap root of this
machine's Debian release, on a clean clone of the repository at HEAD (uncommitted changes are not included).

  --root DIR      where the chroot lives (default /var/tmp/pixood-fresh-check/root); replaced on every run
  --cache DIR     where the base-system tarball and the downloaded .debs are kept
                  (default /var/tmp/pixood-fresh-check/cache)
  --refresh-base  run debootstrap again instead of unpacking the cached base system
  --no-deb-cache  do not keep the downloaded .deb files between runs (each run downloads them again)
  --keep          keep the root after the run for inspection (enter it with: sudo chroot DIR /bin/bash)
  --log FILE      also write everything to FILE (default /var/tmp/pixood-fresh-check/last.log)
  --ref REV       clone this revision instead of HEAD
  --suite NAME    Debian release (default: this machine's, from /etc/os-release)
  --mirror URL    Debian mirror (default http://deb.debian.org/debian)
  --steps LIST    the ./run verbs to run, comma-separated (default demo,test)
  -h, --help      this text
EOF
}

repo=$(cd "$(dirname "$0")/.." && pwd)
base=/var/tmp/pixood-fresh-check
root=$base/root
cache=$base/cache
log=$base/last.log
refresh=0 keep=0 deb_cache=1 ref=HEAD suite="" steps="demo,test"
mirror=http://deb.debian.org/debian
args=("$@")
while [ $# -gt 0 ]; do
  case "$1" in
    --root) root=${2:?--root needs a folder}; shift ;;
    --cache) cache=${2:?--cache needs a folder}; shift ;;
    --refresh-base) refresh=1 ;;
    --no-deb-cache) deb_cache=0 ;;
    --keep) keep=1 ;;
    --log) log=${2:?--log needs a file}; shift ;;
    --ref) ref=${2:?--ref needs a revision}; shift ;;
    --suite) suite=${2:?--suite needs a release name}; shift ;;
    --mirror) mirror=${2:?--mirror needs a URL}; shift ;;
    --steps) steps=${2:?--steps needs a list}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "fresh-check: unknown option '$1'" >&2; usage >&2; exit 2 ;;
  esac
  shift
done

if [ "$(id -u)" -ne 0 ]; then
  echo "[fresh-check] needs root for mount and chroot: re-running with sudo"
  exec sudo -- "$0" "${args[@]}"
fi
for tool in debootstrap git chroot mount flock tar; do
  command -v "$tool" >/dev/null || { echo "fresh-check: '$tool' is not installed" >&2; exit 1; }
done
if [ -z "$suite" ]; then
  suite=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
  [ -n "$suite" ] || { echo "fresh-check: cannot tell this machine's Debian release: pass --suite" >&2; exit 2; }
fi
arch=$(dpkg --print-architecture)
mkdir -p "$(dirname "$root")" "$cache" "$(dirname "$log")"
root=$(cd "$(dirname "$root")" && pwd)/$(basename "$root")
cache=$(cd "$cache" && pwd)
# The root is deleted with rm -rf after its mounts are gone: refuse paths where a slip would hurt.
case "$root" in
  /|/bin|/boot|/dev|/etc|/home|/lib*|/proc|/root|/run|/sbin|/sys|/tmp|/usr|/var|/var/tmp|"$repo"|"$repo"/*)
    echo "fresh-check: refusing --root $root" >&2; exit 2 ;;
  *[[:space:]]*) echo "fresh-check: --root must not contain spaces" >&2; exit 2 ;;
esac
marker=.pixood-fresh-check
if [ -e "$root" ] && [ ! -e "$root/$marker" ] && [ -n "$(ls -A "$root" 2>/dev/null)" ]; then
  echo "fresh-check: $root exists, is not empty and was not made by fresh-check: pick another --root" >&2
  exit 2
fi

exec > >(tee -i "$log") 2>&1
exec 9>"$root.lock"
flock -n 9 || { echo "fresh-check: another fresh-check is using $root (pass --root)" >&2; exit 1; }

say() { echo "[fresh-check] $*"; }
mounts_under_root() { awk -v r="$root/" 'index($5, r) == 1 { print $5 }' /proc/self/mountinfo; }

chroot_pid=""
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  # Processes still running inside the chroot (after Ctrl-C: apt, ninja, the tests) would keep the mounts busy.
  local p pids round
  for round in 1 2 3 4 5; do
    pids=()
    for p in /proc/[0-9]*; do
      [ "$(readlink "$p/root" 2>/dev/null)" = "$root" ] && pids+=("${p#/proc/}")
    done
    [ ${#pids[@]} -eq 0 ] && break
    if [ "$round" -eq 1 ]; then kill -TERM "${pids[@]}" 2>/dev/null || true; else kill -KILL "${pids[@]}" 2>/dev/null || true; fi
    sleep 2
  done
  [ -n "$chroot_pid" ] && wait "$chroot_pid" 2>/dev/null || true
  local m
  for m in $(mounts_under_root | sort -r); do
    umount -R "$m" 2>/dev/null || umount -R -l "$m" 2>/dev/null || true
  done
  if [ -n "$(mounts_under_root)" ]; then
    say "WARNING: still mounted under $root, not deleting it:"; mounts_under_root
  elif [ "$keep" -eq 1 ]; then
    say "root kept: $root (enter: sudo chroot $root /bin/bash; the clone is /root/pixood)"
  elif [ -e "$root" ]; then
    rm -rf --one-file-system "$root"
  fi
  say "log: $log"
  exit "$rc"
}
trap cleanup EXIT
trap 'say "interrupted"; exit 130' INT
trap 'say "terminated"; exit 143' TERM

fmt_time() { printf '%d:%02d' $(($1 / 60)) $(($1 % 60)); }
results=()
record() {  # NAME SECONDS STATUS
  results+=("$(printf '  %-22s %8s  %s' "$1" "$(fmt_time "$2")" "$3")")
  say "step '$1': $3 in $(fmt_time "$2") ($2 s)"
}

sha=$(git -C "$repo" rev-parse --verify "$ref^{commit}")
say "$(date -u '+%Y-%m-%d %H:%M:%S UTC'): Debian $suite/$arch, commit $sha ($(git -C "$repo" log -1 --format=%s "$sha"))"
[ "$ref" = HEAD ] && [ -n "$(git -C "$repo" status --porcelain)" ] && \
  say "note: the working tree has uncommitted changes; they are not part of this check (commit first)"
say "root: $root, cache: $cache"

# 1. Base system: debootstrap once into a tarball, then a pristine unpack for every run.
tarball=$cache/$suite-$arch-minbase.tar.gz
t0=$SECONDS
for m in $(mounts_under_root | sort -r); do umount -R "$m"; done  # left over by a killed run
rm -rf --one-file-system "$root"
(
  flock 8
  if [ "$refresh" -eq 1 ] || [ ! -f "$tarball" ]; then
    say "debootstrap --variant=minbase $suite from $mirror (cached afterwards as $tarball)"
    stage=$(mktemp -d "$cache/debootstrap.XXXXXX")
    debootstrap --variant=minbase --arch="$arch" "$suite" "$stage" "$mirror"
    rm -f "$stage"/var/cache/apt/archives/*.deb
    tar --numeric-owner -C "$stage" -czf "$tarball.part" .
    mv "$tarball.part" "$tarball"
    rm -rf --one-file-system "$stage"
  fi
) 8>"$cache/base.lock"
mkdir -p "$root"
touch "$root/$marker"  # first, so that a run killed while unpacking leaves a root the next run may replace
tar --numeric-owner -C "$root" -xzf "$tarball"
record "base system" $((SECONDS - t0)) ok

# 2. What a chroot needs: kernel file systems, name resolution, the release's apt sources.
t0=$SECONDS
mount -t proc proc "$root/proc"
mount --rbind /sys "$root/sys" && mount --make-rslave "$root/sys"
mount --rbind /dev "$root/dev" && mount --make-rslave "$root/dev"
# apt in a second concurrent check would fail on the shared archive's lock: that run downloads instead.
exec 7>"$cache/apt-archives.lock"
if [ "$deb_cache" -eq 1 ] && ! flock -n 7; then
  say "the .deb cache is in use by another fresh-check: this run downloads its packages"
  deb_cache=0
fi
if [ "$deb_cache" -eq 1 ]; then
  mkdir -p "$cache/apt-archives/partial"
  mount --bind "$cache/apt-archives" "$root/var/cache/apt/archives" && mount --make-private "$root/var/cache/apt/archives"
fi
cp -L /etc/resolv.conf "$root/etc/resolv.conf"
rm -f "$root/etc/apt/sources.list"
cat > "$root/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $mirror
Suites: $suite $suite-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: $suite-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
# No daemon started by a package's postinst may outlive the run (none in today's list; cheap insurance).
printf '#!/bin/sh\nexit 101\n' > "$root/usr/sbin/policy-rc.d" && chmod +x "$root/usr/sbin/policy-rc.d"

# 3. A clean clone of the commit (not the working tree), owned by the chroot's root like a user's own clone.
git -c safe.directory='*' clone --quiet --no-checkout --no-hardlinks "$repo" "$root/root/pixood"
git -C "$root/root/pixood" -c advice.detachedHead=false checkout --quiet --detach "$sha"
record "chroot + clone" $((SECONDS - t0)) ok

# 4. The README's commands, each in a clean environment (nothing of this shell's variables, e.g. CCACHE_DIR).
in_chroot() {
  chroot "$root" /usr/bin/env -i HOME=/root LANG=C.UTF-8 TERM="${TERM:-dumb}" \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    /bin/bash -c 'cd /root/pixood && exec "$@"' bash "$@" </dev/null &
  chroot_pid=$!
  local rc=0
  wait "$chroot_pid" || rc=$?
  chroot_pid=""
  return "$rc"
}
failed=0
IFS=, read -r -a verbs <<< "$steps"
for verb in "${verbs[@]}"; do
  say "=== ./run $verb"
  t0=$SECONDS
  if in_chroot ./run "$verb"; then
    record "./run $verb" $((SECONDS - t0)) ok
  else
    rc=$?
    record "./run $verb" $((SECONDS - t0)) "FAILED (exit $rc)"
    failed=1
  fi
done

say "summary (Debian $suite, commit ${sha:0:12}):"
printf '%s\n' "${results[@]}"
if [ "$failed" -ne 0 ]; then
  say "FAILED"
  exit 1
fi
say "passed"
