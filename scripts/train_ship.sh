#!/usr/bin/env bash
# Trains CONFIG into a fresh run directory beside DEST and puts it in DEST's place only when the
# training ran to its end: exit 0 and its eval report written (a run cut by TIMEOUT_S stops
# cleanly, exit 0, with no report). Otherwise DEST stays as it was and the fresh run stays beside
# it for a look or a `--resume`. Prints the run directory that holds the result on its last line.
#   bash scripts/train_ship.sh configs/balance.yaml checkpoints/shipped-balance [KEY=VALUE ...]
# Env: TWOWHEEL (the command; default `python3 -m twowheel`), TIMEOUT_S (cut the training then).
set -uo pipefail
cfg=$1 dest=${2%/}
shift 2
fresh="$(dirname "$dest")/$(basename "$cfg" .yaml)-$(date +%Y%m%d-%H%M%S)-$$"
${TIMEOUT_S:+timeout "$TIMEOUT_S"} ${TWOWHEEL:-python3 -m twowheel} train "$cfg" "$@" --run-dir "$fresh"
rc=$?
if [ "$rc" -ne 0 ] || [ ! -f "$fresh/eval/report.json" ]; then
  echo "train_ship: the training did not finish (exit $rc); $dest is unchanged, the run is $fresh" >&2
  echo "$fresh"
  exit $((rc == 0 ? 1 : rc))
fi
if [ -e "$dest" ]; then
  mv "$dest" "$fresh.replaced" && rm -rf "$fresh.replaced"
fi
mv "$fresh" "$dest"
echo "train_ship: $dest is the new run"
echo "$dest"
