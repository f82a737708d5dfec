#!/usr/bin/env bash
# Loads seamtrack's live page in Debian's headless Chromium, saves a screenshot and
# checks the rendered DOM: the page fetched /status (body data-status="ok"), the
# snapshot <img> loaded (data-loaded="1") and the key numbers are numbers.
#
# usage: live_page_check.sh BASE_URL OUT_PNG [OUT_DOM_HTML]
#   BASE_URL  e.g. http://127.0.0.1:8080/  (the page itself is requested)
#   OUT_PNG   screenshot path (WINDOW_SIZE, default 1280x900)
#   OUT_DOM   optional: where to keep the dumped DOM (default: next to OUT_PNG, .dom.html)
# env:
#   LIVE_PAGE_ALLOW_INVALID=1   accept "—" offsets and NOT VALID (e.g. no groove in view)
#   CHROMIUM=/path/to/chromium  (default /usr/bin/chromium)
#   VIRTUAL_TIME_MS=4000        virtual time budget per run
#   WINDOW_SIZE=1280,900        browser window (e.g. 400,900 for a small screen)
# exit: 0 ok, 1 a check failed, 2 usage / chromium missing or failed
set -u -o pipefail

if [[ $# -lt 2 ]]; then
    echo "usage: $0 BASE_URL OUT_PNG [OUT_DOM_HTML]" >&2
    exit 2
fi
URL="$1"
OUT_PNG="$2"
OUT_DOM="${3:-${OUT_PNG%.png}.dom.html}"
CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
BUDGET="${VIRTUAL_TIME_MS:-4000}"
WINDOW="${WINDOW_SIZE:-1280,900}"
ALLOW_INVALID="${LIVE_PAGE_ALLOW_INVALID:-0}"

if [[ ! -x "$CHROMIUM" ]]; then
    echo "live_page_check: $CHROMIUM not found" >&2
    exit 2
fi
mkdir -p "$(dirname "$OUT_PNG")" "$(dirname "$OUT_DOM")"

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

run_chromium() {  # extra args...; each run gets its own fresh profile
    local profile
    profile="$(mktemp -d -p "$WORK" profile.XXXXXX)"
    timeout -k 5 60 "$CHROMIUM" --headless --no-sandbox --disable-gpu --disable-quic \
        --no-first-run --disable-background-networking --disable-component-update \
        --disable-sync --disable-extensions --disable-default-apps --mute-audio \
        --hide-scrollbars --user-data-dir="$profile" \
        --virtual-time-budget="$BUDGET" --window-size="$WINDOW" "$@"
}

rm -f "$OUT_PNG"
if ! run_chromium --screenshot="$OUT_PNG" "$URL" >"$WORK/shot.out" 2>"$WORK/shot.err"; then
    echo "live_page_check: chromium --screenshot failed" >&2
    tail -n 20 "$WORK/shot.err" >&2
    exit 2
fi
if ! run_chromium --dump-dom "$URL" >"$OUT_DOM" 2>"$WORK/dom.err"; then
    echo "live_page_check: chromium --dump-dom failed" >&2
    tail -n 20 "$WORK/dom.err" >&2
    exit 2
fi

fail=0
check() {  # description, command...
    local what="$1"; shift
    if "$@"; then
        echo "ok   - $what"
    else
        echo "FAIL - $what" >&2
        fail=1
    fi
}

# The whole DOM on one line, for simple regexes.
DOM="$(tr '\n' ' ' <"$OUT_DOM")"
text_of() {  # id -> text content of the element (no nested tags in these)
    grep -oE "id=\"$1\"[^>]*>[^<]*<" <<<"$DOM" | head -n 1 | sed -E 's/^[^>]*>//; s/<$//'
}
tag_of() {  # id -> the start tag
    grep -oE "<[a-z]+ [^>]*id=\"$1\"[^>]*>" <<<"$DOM" | head -n 1
}

is_png() { [[ -s "$OUT_PNG" ]] && [[ "$(head -c 8 "$OUT_PNG" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]]; }
body_ok() { grep -qE '<body[^>]*data-status="ok"' <<<"$DOM"; }
img_loaded() { local t; t="$(tag_of snapshot)"; [[ "$t" == *'data-loaded="1"'* && "$t" == *'src="'*snapshot.jpg* ]]; }
is_offset() {  # "+18.012", "-17.004", or "—" when invalid is allowed
    local v; v="$(text_of "$1")"
    echo "     $1 = '$v'"
    [[ "$v" =~ ^[+-]?[0-9]+\.[0-9]{3}$ ]] || { [[ "$ALLOW_INVALID" == 1 && "$v" == "—" ]]; }
}
is_percent() { local v; v="$(text_of "$1")"; echo "     $1 = '$v'"; [[ "$v" =~ ^[0-9]{1,3}\ %$ ]]; }
is_mode() { local v; v="$(text_of mode)"; echo "     mode = '$v'"; [[ "$v" =~ ^(detecting|tracking|lost)$ ]]; }
is_valid() {
    local v; v="$(text_of valid)"; echo "     valid = '$v'"
    [[ "$v" == "VALID" ]] || { [[ "$ALLOW_INVALID" == 1 && "$v" == "NOT VALID" ]]; }
}
no_nodata_banner() { ! grep -q 'NO DATA' <<<"$(text_of banner)"; }

check "screenshot is a PNG ($OUT_PNG)" is_png
check "body data-status=\"ok\" (a /status fetch succeeded and is fresh)" body_ok
check "snapshot <img> loaded (data-loaded=\"1\")" img_loaded
check "groove offset is a number" is_offset groove-offset
check "calibration offset is a number" is_offset calibration-offset
check "groove confidence is a percentage" is_percent groove-confidence
check "mode is detecting/tracking/lost" is_mode
check "VALID indicator" is_valid
check "no NO DATA banner" no_nodata_banner

if [[ $fail -ne 0 ]]; then
    echo "live_page_check: FAILED (DOM kept in $OUT_DOM)" >&2
    exit 1
fi
echo "live_page_check: OK ($OUT_PNG)"
exit 0
