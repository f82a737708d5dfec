#!/usr/bin/env bash
# CTest integration.deb_install: the package's maintainer scripts run by the real
# dpkg, adduser and deb-systemd-helper -- in a private mount namespace whose /usr,
# /etc and /var are overlays (writes go to a tmpfs) and whose /run is an empty
# tmpfs, so the host's files, users, dpkg database and systemd are never touched.
# systemctl and deb-systemd-invoke are stubs that log what they were asked to do.
#   A. no running systemd (a chroot, a container): install creates the seamtrack
#      system user and /var/lib/seamtrack (seamtrack:seamtrack 0750), enables the
#      unit only when the operator does, registers the conffile, and calls no
#      systemctl at all;
#   B. systemd running, reinstall (the upgrade path): the user is not made twice,
#      a running service is try-restarted, never started;
#   C. an invalid /etc/seamtrack/seamtrack.yaml: the upgrade neither starts nor
#      restarts, says why, keeps the admin's file, and dpkg still succeeds;
#   D. remove: the service is stopped, the configuration and /var/lib/seamtrack stay;
#   E. purge: both are gone, the enablement too; the user stays;
#   F. a fresh install with systemd running does not start the service (the shipped
#      file names the simulated camera) and says how to.
# Skipped (exit 77) where the machine does not allow unshare -m (needs root with
# CAP_SYS_ADMIN); a missing tool fails it.
# usage: deb_install_test.sh CPACK BUILD_DIR VERSION
set -uo pipefail
fail() { echo "deb_install_test: FAIL: $*" >&2; exit 1; }
note() { echo "deb_install_test: $*"; }

if [[ ${1:-} == --inside ]]; then
    deb=$2 S=$3
    # --- the throwaway system: overlays over /usr /etc /var, an empty /run
    mount -t tmpfs -o mode=0755 seamtrack-deb-install "$S" || fail "mount tmpfs $S"
    for d in usr etc var; do
        mkdir "$S/$d.upper" "$S/$d.work"
        mount -t overlay overlay -o "lowerdir=/$d,upperdir=$S/$d.upper,workdir=$S/$d.work" "/$d" ||
            fail "overlay over /$d"
    done
    mount -t tmpfs -o mode=0755 seamtrack-deb-run /run || fail "tmpfs over /run"
    mkdir -p "$S/stub" /run/lock
    log=$S/systemd.log
    : >"$log"
    # deb-systemd-invoke and systemctl only log. deb-systemd-helper's own offline
    # `systemctl --root=/ preset` (how it enables a unit where systemctl is
    # installed) reaches the real systemctl: it edits only the overlaid /etc.
    real_systemctl=$(command -v systemctl || true)
    printf '#!/bin/sh\necho "deb-systemd-invoke $*" >>"%s"\n' "$log" >"$S/stub/deb-systemd-invoke"
    printf '#!/bin/sh\ncase " $* " in *" --root="*) exec %s "$@" ;; esac\necho "systemctl $*" >>"%s"\n' \
        "${real_systemctl:-false}" "$log" >"$S/stub/systemctl"
    chmod 755 "$S/stub/deb-systemd-invoke" "$S/stub/systemctl"
    export PATH=$S/stub:/usr/sbin:/usr/bin:/sbin:/bin DEBIAN_FRONTEND=noninteractive
    dpkg_() {  # dpkg_ ARGS...: quiet unless it fails; its output in $S/dpkg.out
        dpkg --force-confdef --force-confold "$@" >"$S/dpkg.out" 2>&1 || { cat "$S/dpkg.out" >&2; fail "dpkg $*"; }
    }
    conf=/etc/seamtrack/seamtrack.yaml
    wants=/etc/systemd/system/multi-user.target.wants/seamtrackd.service
    getent passwd seamtrack >/dev/null && fail "a seamtrack user exists before the install (overlay not private?)"
    dpkg-query -W seamtrack >/dev/null 2>&1 && fail "seamtrack is already installed on this machine: the test needs it absent"

    # A. no running systemd
    [[ -d /run/systemd/system ]] && fail "/run/systemd/system inside the namespace"
    dpkg_ -i "$deb"
    [[ $(dpkg-query -W -f='${Status}' seamtrack) == "install ok installed" ]] || fail "A: not installed"
    IFS=: read -r _ _ uid gid _ home shell < <(getent passwd seamtrack) || fail "A: no seamtrack user"
    ((uid < 1000)) || fail "A: seamtrack is not a system user (uid $uid)"
    [[ $shell == /usr/sbin/nologin ]] || fail "A: seamtrack's shell is $shell"
    [[ $(getent group seamtrack | cut -d: -f3) == "$gid" ]] || fail "A: seamtrack's group is not seamtrack"
    [[ $home == /var/lib/seamtrack ]] || fail "A: seamtrack's home is $home"
    [[ $(stat -c '%U:%G %a' /var/lib/seamtrack) == "seamtrack:seamtrack 750" ]] ||
        fail "A: /var/lib/seamtrack is $(stat -c '%U:%G %a' /var/lib/seamtrack)"
    [[ -e $wants ]] && fail "A: a first install enabled the unit (the shipped file names the simulated camera)"
    mkdir -p "$(dirname "$wants")"  # the operator, after configuring: systemctl enable (a stub here)
    ln -s /lib/systemd/system/seamtrackd.service "$wants"
    dpkg-query -W -f='${Conffiles}' seamtrack | grep -q "$conf" || fail "A: $conf is not a registered conffile"
    [[ -x /usr/bin/seamtrackd && -f $conf ]] || fail "A: files missing"
    [[ -s $log ]] && fail "A: systemctl was called without a running systemd: $(cat "$log")"
    note "A (no systemd): installed; user seamtrack uid $uid, shell $shell; /var/lib/seamtrack seamtrack:seamtrack 750; unit not enabled; no systemctl call"

    # B. systemd running, the upgrade path (reinstall)
    mkdir -p /run/systemd/system
    : >"$log"
    dpkg_ -i "$deb"
    [[ $(grep -c '^seamtrack:' /etc/passwd) == 1 ]] || fail "B: seamtrack is in /etc/passwd $(grep -c '^seamtrack:' /etc/passwd) times"
    grep -qx 'deb-systemd-invoke try-restart seamtrackd.service' "$log" || fail "B: no try-restart: $(cat "$log")"
    grep -q 'deb-systemd-invoke start' "$log" && fail "B: an upgrade started the service: $(cat "$log")"
    [[ $(readlink "$wants") == /lib/systemd/system/seamtrackd.service ]] || fail "B: the upgrade dropped the operator's enablement"
    note "B (upgrade): user kept (once), $(tr '\n' ';' <"$log")"

    # C. invalid configuration
    sed -i 's/^  focal_px: .*/  focal_px: -3/' "$conf"
    : >"$log"
    dpkg_ -i "$deb"
    grep -q 'deb-systemd-invoke \(start\|restart\|try-restart\)' "$log" && fail "C: started with an invalid file: $(cat "$log")"
    grep -q 'geometry.focal_px' "$S/dpkg.out" || fail "C: the refusal does not name the key: $(cat "$S/dpkg.out")"
    grep -q 'seamtrackd was not started' "$S/dpkg.out" || fail "C: no 'not started' message"
    grep -q 'focal_px: -3' "$conf" || fail "C: the admin's edit of $conf was overwritten"
    note "C (invalid config): not (re)started; postinst said: $(grep -E 'focal_px|not started' "$S/dpkg.out" | tr '\n' ' ')"

    # D. remove
    : >"$log"
    dpkg_ -r seamtrack
    grep -qx 'deb-systemd-invoke stop seamtrackd.service' "$log" || fail "D: not stopped: $(cat "$log")"
    [[ ! -e /usr/bin/seamtrackd ]] || fail "D: /usr/bin/seamtrackd left"
    [[ -f $conf && -d /var/lib/seamtrack ]] || fail "D: remove deleted the configuration or /var/lib/seamtrack"
    note "D (remove): stopped; $conf and /var/lib/seamtrack kept"

    # E. purge
    touch /var/lib/seamtrack/snapshot.jpg
    dpkg_ -P seamtrack
    [[ ! -e /var/lib/seamtrack ]] || fail "E: /var/lib/seamtrack left after purge"
    [[ ! -e /etc/seamtrack ]] || fail "E: /etc/seamtrack left after purge: $(ls -A /etc/seamtrack)"
    [[ ! -e $wants ]] || fail "E: the enablement symlink left after purge"
    getent passwd seamtrack >/dev/null || fail "E: purge deleted the seamtrack user"
    note "E (purge): /var/lib/seamtrack, /etc/seamtrack and the enablement gone; user kept"

    # F. fresh install, systemd running
    : >"$log"
    dpkg_ -i "$deb"
    grep -q 'deb-systemd-invoke \(start\|restart\|try-restart\)' "$log" && fail "F: a first install started the service: $(cat "$log")"
    grep -q "systemctl enable --now seamtrackd" "$S/dpkg.out" || fail "F: no word on how to start it"
    [[ -e $wants ]] && fail "F: a first install enabled the unit"
    [[ $(stat -c '%U:%G %a' /var/lib/seamtrack) == "seamtrack:seamtrack 750" ]] || fail "F: /var/lib/seamtrack"
    note "F (fresh install): not started; $(tr '\n' ';' <"$log")"
    exit 0
fi

if [[ $# -ne 3 ]]; then
    echo "usage: $0 CPACK BUILD_DIR VERSION" >&2
    exit 2
fi
cpack=$1 build=$2 version=$3
for tool in "$cpack" dpkg dpkg-query dpkg-shlibdeps unshare mount adduser deb-systemd-helper getent; do
    command -v "$tool" >/dev/null || fail "$tool not found (scripts/setup.sh installs util-linux, dpkg-dev, adduser, init-system-helpers)"
done
if ! unshare -m --propagation private true 2>/dev/null; then
    echo "deb_install_test: SKIP: this machine cannot run unshare -m (needs root with CAP_SYS_ADMIN)"
    exit 77
fi
scratch=$(mktemp -d "${TMPDIR:-/tmp}/seamtrack-deb-install.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
"$cpack" --config "$build/CPackConfig.cmake" -G DEB -B "$scratch/cpack" >"$scratch/cpack.log" 2>&1 ||
    { cat "$scratch/cpack.log" >&2; fail "cpack failed"; }
deb=$scratch/cpack/seamtrack_${version}_amd64.deb
[[ -f $deb ]] || fail "cpack made no $(basename "$deb")"
mkdir "$scratch/ns"
t=$SECONDS
unshare -m --propagation private bash "$0" --inside "$deb" "$scratch/ns" || exit 1
note "passed ($((SECONDS - t)) s in the namespace)"
