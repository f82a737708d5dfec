#!/usr/bin/env bash
# CTest integration.deb_package: the Debian package from this build tree
# (packaging/debian.cmake), checked as a plant PC would get it --
#   1. cpack -G DEB from the built release tree (no build; seconds);
#   2. control fields (name, version, amd64, Depends from dpkg-shlibdeps plus
#      adduser and init-system-helpers), conffiles, the maintainer scripts;
#   3. the file list (dpkg-deb -c): the paths the package must hold, only the two
#      product binaries in /usr/bin, nothing outside the package's own places,
#      everything root-owned;
#   4. lintian: 0 errors (every tag is printed, with the warning count);
#   5. the unit: its paths and user match the package, systemd-analyze verify;
#   6. dpkg-deb -x into a scratch root and the packaged seamtrackd run from there:
#      --version, --print-config on the packaged config (as the build tree's
#      binary prints it for deploy/seamtrack.yaml) and exit 2 on a broken copy
#      (what the postinst relies on to not start a half-configured service);
#      stripped, BIND_NOW, no RPATH, every shared library found.
# A missing tool fails the test, naming it (scripts/setup.sh installs them).
# usage: deb_package_test.sh CPACK BUILD_DIR SOURCE_DIR VERSION
set -uo pipefail

if [[ $# -ne 4 ]]; then
    echo "usage: $0 CPACK BUILD_DIR SOURCE_DIR VERSION" >&2
    exit 2
fi
cpack=$1 build=$2 src=$3 version=$4
fail() { echo "deb_package_test: FAIL: $*" >&2; exit 1; }
note() { echo "deb_package_test: $*"; }

for tool in "$cpack" dpkg-deb dpkg-shlibdeps lintian readelf ldd systemd-analyze; do
    command -v "$tool" >/dev/null ||
        fail "$tool not found (scripts/setup.sh installs cmake, dpkg-dev, lintian, binutils, systemd)"
done

scratch=$(mktemp -d "${TMPDIR:-/tmp}/seamtrack-deb-test.XXXXXX")
trap 'rm -rf "$scratch"' EXIT

# --- 1. the package
t=$SECONDS
"$cpack" --config "$build/CPackConfig.cmake" -G DEB -B "$scratch/cpack" >"$scratch/cpack.log" 2>&1 ||
    { cat "$scratch/cpack.log" >&2; fail "cpack failed"; }
name=seamtrack_${version}_amd64.deb
deb=$scratch/cpack/$name
[[ -f $deb ]] || { cat "$scratch/cpack.log" >&2; fail "cpack made no $name"; }
note "package $name, $(stat -c %s "$deb") bytes (cpack $((SECONDS - t)) s)"

# --- 2. control
field() { dpkg-deb --field "$deb" "$1"; }
[[ $(field Package) == seamtrack ]] || fail "Package: $(field Package)"
[[ $(field Version) == "$version" ]] || fail "Version: $(field Version), not the project's $version"
[[ $(field Architecture) == amd64 ]] || fail "Architecture: $(field Architecture)"
for f in Maintainer Section Priority Description Installed-Size; do
    [[ -n $(field "$f") ]] || fail "no $f field"
done
depends=$(field Depends)
note "Depends: $depends"
# adduser and init-system-helpers for the maintainer scripts, the rest from
# dpkg-shlibdeps: libc6 and the libraries the binaries link.
for dep in adduser init-system-helpers libc6 libstdc++6 libopencv-core libaravis-0.8 libmodbus libyaml-cpp; do
    [[ ", $depends" == *", $dep"* ]] || fail "Depends lacks $dep: $depends"
done
dpkg-deb --control "$deb" "$scratch/control" || fail "dpkg-deb --control"
[[ $(cat "$scratch/control/conffiles") == /etc/seamtrack/seamtrack.yaml ]] ||
    fail "conffiles is not exactly /etc/seamtrack/seamtrack.yaml: $(cat "$scratch/control/conffiles")"
for s in postinst prerm postrm; do
    f=$scratch/control/$s
    [[ -x $f ]] || fail "no executable $s"
    [[ $(head -n1 "$f") == "#!/bin/sh" ]] || fail "$s does not start with #!/bin/sh"
    grep -qx 'set -e' "$f" || fail "$s has no 'set -e'"
    sh -n "$f" || fail "$s: sh -n"
done
ctl=$scratch/control
grep -q 'adduser --system' "$ctl/postinst" || fail "postinst creates no system user"
grep -q 'getent passwd seamtrack' "$ctl/postinst" || fail "postinst does not check for an existing user (idempotence)"
grep -q 'chown seamtrack: /var/lib/seamtrack' "$ctl/postinst" || fail "postinst does not hand /var/lib/seamtrack to seamtrack"
grep -q -- '--print-config' "$ctl/postinst" || fail "postinst does not validate the configuration before starting"
grep -q '/run/systemd/system' "$ctl/postinst" || fail "postinst does not handle an absent systemd"
grep -q 'rm -rf /var/lib/seamtrack' "$ctl/postrm" || fail "postrm does not delete /var/lib/seamtrack on purge"
[[ $(grep -c 'rm -rf /var/lib/seamtrack' "$ctl/postrm") == 1 ]] || fail "postrm deletes /var/lib/seamtrack more than once"
sed -n '/^    purge)/,/;;/p' "$ctl/postrm" | grep -q 'rm -rf /var/lib/seamtrack' ||
    fail "postrm deletes /var/lib/seamtrack outside its purge case"
note "control: conffiles, postinst, prerm, postrm ok"

# --- 3. the file list
dpkg-deb --contents "$deb" >"$scratch/contents" || fail "dpkg-deb --contents"
# "MODE OWNER PATH" for every entry (symlinks would show " -> target": none expected)
awk '{print $1, $2, $6}' "$scratch/contents" >"$scratch/entries"
want=(
    "-rwxr-xr-x root/root ./usr/bin/seamtrackd"
    "-rwxr-xr-x root/root ./usr/bin/seamtrack"
    "-rw-r--r-- root/root ./etc/seamtrack/seamtrack.yaml"
    "-rw-r--r-- root/root ./lib/systemd/system/seamtrackd.service"
    "-rw-r--r-- root/root ./usr/share/doc/seamtrack/copyright"
    "-rw-r--r-- root/root ./usr/share/doc/seamtrack/changelog.gz"
    "-rw-r--r-- root/root ./usr/share/man/man8/seamtrackd.8.gz"
    "-rw-r--r-- root/root ./usr/share/man/man1/seamtrack.1.gz"
)
for w in "${want[@]}"; do
    grep -qxF -- "$w" "$scratch/entries" || { cat "$scratch/contents"; fail "missing: $w"; }
done
bins=$(awk '$3 ~ /^\.\/usr\/bin\/./ {print $3}' "$scratch/entries" | sort | tr '\n' ' ')
[[ $bins == "./usr/bin/seamtrack ./usr/bin/seamtrackd " ]] || fail "/usr/bin holds more than the product binaries: $bins"
stray=$(awk '{print $3}' "$scratch/entries" |
    grep -Ev '^\./(etc/|etc/seamtrack/.*|lib/|lib/systemd/|lib/systemd/system/.*|usr/|usr/bin/.*|usr/share/|usr/share/doc/|usr/share/doc/seamtrack/.*|usr/share/man/|usr/share/man/man[18]/.*)?$' || true)
[[ -z $stray ]] || fail "entries outside the package's places: $stray"
notroot=$(awk '$2 != "root/root"' "$scratch/entries")
[[ -z $notroot ]] || fail "entries not owned by root: $notroot"
grep -q ' -> ' "$scratch/contents" && fail "unexpected symlinks: $(grep ' -> ' "$scratch/contents")"
nfiles=$(grep -c '^-' "$scratch/contents")
ndirs=$(grep -c '^d' "$scratch/contents")
bytes=$(awk '/^-/ {s += $3} END {print s}' "$scratch/contents")
note "dpkg-deb -c: $nfiles files, $ndirs directories, $bytes bytes unpacked; /usr/bin: $bins"
awk '/^-/ {printf "deb_package_test:   %10d %s\n", $3, $6}' "$scratch/contents"

# --- 4. lintian
t=$SECONDS
lintian --fail-on error --tag-display-limit 0 "$deb" >"$scratch/lintian.txt" 2>"$scratch/lintian.err"
lrc=$?
errors=$(grep -c '^E: ' "$scratch/lintian.txt")
warnings=$(grep -c '^W: ' "$scratch/lintian.txt")
note "lintian $(lintian --print-version): $errors errors, $warnings warnings ($((SECONDS - t)) s)"
sed 's/^/deb_package_test:   /' "$scratch/lintian.txt"
grep -v 'running with root privileges' "$scratch/lintian.err" | sed 's/^/deb_package_test:   lintian: /'
((errors == 0)) || fail "lintian: $errors errors"
((lrc == 0)) || fail "lintian exited $lrc"

# --- 5. the unit matches the package
root=$scratch/root
dpkg-deb --extract "$deb" "$root" || fail "dpkg-deb --extract"
unit=$root/lib/systemd/system/seamtrackd.service
grep -qx 'ExecStart=/usr/bin/seamtrackd --config /etc/seamtrack/seamtrack.yaml' "$unit" ||
    fail "the unit's ExecStart is not the packaged binary and conffile: $(grep ^ExecStart "$unit")"
grep -qx 'User=seamtrack' "$unit" || fail "the unit does not run as User=seamtrack"
grep -qx 'StateDirectory=seamtrack' "$unit" || fail "the unit has no StateDirectory=seamtrack (/var/lib/seamtrack)"
grep -q '^DynamicUser=yes' "$unit" && fail "the unit still has DynamicUser=yes (the package makes a static user)"
doc=$(sed -n 's|^Documentation=file:||p' "$unit")
[[ -f $root$doc ]] || fail "the unit's Documentation=file:$doc is not in the package"
# systemd-analyze checks the file; ExecStart must exist, so point it into the root.
sed "s|^ExecStart=/usr/bin/seamtrackd|ExecStart=$root/usr/bin/seamtrackd|" "$unit" >"$scratch/seamtrackd.service"
systemd-analyze verify "$scratch/seamtrackd.service" || fail "systemd-analyze verify seamtrackd.service"
exposure=$(systemd-analyze security --offline=yes "$scratch/seamtrackd.service" 2>/dev/null |
    sed -n 's/.*Overall exposure level for seamtrackd.service: //p')
note "unit: ExecStart, User, StateDirectory, Documentation ok; systemd-analyze verify ok; security exposure ${exposure:-?}"

# --- 6. the packaged binaries, run from the unpacked root
d=$root/usr/bin/seamtrackd
for b in "$d" "$root/usr/bin/seamtrack"; do
    readelf -S "$b" | grep -Eq '\.symtab|\.debug_' && fail "$b is not stripped"
    readelf -d "$b" | grep -Eq 'RPATH|RUNPATH' && fail "$b has an RPATH: $(readelf -d "$b" | grep -E 'RPATH|RUNPATH')"
    readelf -d "$b" | grep -q 'BIND_NOW' || fail "$b is not linked with -z now"
    missing=$(ldd "$b" | grep 'not found')
    [[ -z $missing ]] || fail "$b: shared libraries not found: $missing"
    ldd "$b" | grep -qF "$build" && fail "$b loads a library from the build tree"
done
note "binaries: stripped, BIND_NOW, no RPATH, $(ldd "$d" | grep -c '=> /') shared libraries all from the system (no LD_LIBRARY_PATH)"

v=$("$d" --version) || fail "packaged seamtrackd --version exited $?"
[[ $v == "seamtrackd $version" ]] || fail "packaged seamtrackd --version: $v"
"$d" --config "$root/etc/seamtrack/seamtrack.yaml" --print-config >"$scratch/print-config.yaml" 2>"$scratch/print-config.err" ||
    { cat "$scratch/print-config.err" >&2; fail "packaged seamtrackd --print-config exited non-zero"; }
"$build/bin/seamtrackd" --config "$src/deploy/seamtrack.yaml" --print-config >"$scratch/print-config.build.yaml" ||
    fail "build/bin/seamtrackd --print-config"
diff -u "$scratch/print-config.build.yaml" "$scratch/print-config.yaml" ||
    fail "the packaged seamtrackd prints another configuration than build/bin/seamtrackd for deploy/seamtrack.yaml"
grep -qx 'camera:' "$scratch/print-config.yaml" || fail "--print-config printed no camera section"
note "packaged seamtrackd --version: $v; --print-config: $(wc -l <"$scratch/print-config.yaml") lines, exit 0, the same as build/bin's"
sed -n '1,4p' "$scratch/print-config.yaml" | sed 's/^/deb_package_test:   /'
sed 's/^  focal_px: .*/  focal_px: -3/' "$root/etc/seamtrack/seamtrack.yaml" >"$scratch/bad.yaml"
"$d" --config "$scratch/bad.yaml" --print-config >/dev/null 2>"$scratch/bad.err"
brc=$?
((brc == 2)) || fail "packaged seamtrackd --print-config on an invalid file exited $brc, not 2"
grep -q 'geometry.focal_px' "$scratch/bad.err" || fail "the refusal does not name the key: $(cat "$scratch/bad.err")"
note "invalid config refused: exit 2, $(cat "$scratch/bad.err")"
"$root/usr/bin/seamtrack" --help >/dev/null || fail "packaged seamtrack --help exited $?"
note "passed"
