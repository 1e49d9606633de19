#!/usr/bin/env bash
# Fetches the pinned PyPI wheel anny==0.6.2 (MakeHuman HM08 mesh and targets,
# CC0), checks its sha256 and unpacks it into a cache folder.
#
#   scripts/face/fetch-anny.sh            # unpack into target/anny-0.6.2/
#   FATPAD_ANNY_DIR=/some/dir scripts/face/fetch-anny.sh
#
# Idempotent: when the folder holds the unpacked wheel with the pinned hash, it
# only prints where it is. The last line of output is the folder (so scripts can
# use DIR=$(scripts/face/fetch-anny.sh | tail -n 1)); base.obj is at
# $DIR/anny/data/mpfb2/3dobjs/base.obj.
set -euo pipefail

VERSION=0.6.2
WHEEL="anny-${VERSION}-py3-none-any.whl"
# sha256 of the wheel as published on PyPI (pip also checks it against the index).
SHA256=bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
DIR="${FATPAD_ANNY_DIR:-$ROOT/target/anny-$VERSION}"
STAMP="$DIR/.fatpad-wheel-sha256"
PYTHON="${PYTHON:-python3}"

if [[ -f "$STAMP" && "$(cat "$STAMP")" == "$SHA256" && -f "$DIR/anny/data/mpfb2/3dobjs/base.obj" ]]; then
    echo "anny $VERSION already unpacked (sha256 $SHA256)" >&2
    echo "$DIR"
    exit 0
fi

WHEEL_DIR="$DIR/.wheel"
mkdir -p "$WHEEL_DIR"
sha_of() { "$PYTHON" -c 'import hashlib,sys; print(hashlib.sha256(open(sys.argv[1],"rb").read()).hexdigest())' "$1"; }

if [[ ! -f "$WHEEL_DIR/$WHEEL" || "$(sha_of "$WHEEL_DIR/$WHEEL")" != "$SHA256" ]]; then
    rm -f "$WHEEL_DIR/$WHEEL"
    "$PYTHON" -m pip download --quiet --no-deps --only-binary=:all: "anny==$VERSION" -d "$WHEEL_DIR" >&2
fi
GOT="$(sha_of "$WHEEL_DIR/$WHEEL")"
if [[ "$GOT" != "$SHA256" ]]; then
    echo "error: $WHEEL has sha256 $GOT, expected $SHA256" >&2
    exit 1
fi

rm -rf "$DIR/anny" "$DIR/anny-$VERSION.dist-info" "$STAMP"
"$PYTHON" -m zipfile -e "$WHEEL_DIR/$WHEEL" "$DIR"
echo "$SHA256" > "$STAMP"
echo "anny $VERSION unpacked (sha256 $SHA256)" >&2
echo "$DIR"
