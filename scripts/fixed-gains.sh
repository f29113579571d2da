# Sourced by the adapt scripts: $departure and $oracle, the departure-tuned and oracle gains of
# GAINS (a summary.json; default the committed default voyage's) as `--departure-gains` and
# `--offline-gains` take them, and $bin, the detune binary (DETUNE_BIN, built if missing).
gains=${GAINS:-docs/results/adapt-default/summary.json}
bin=${DETUNE_BIN:-target/release/detune}
[ -x "$bin" ] || cargo build --release
joined() { python3 -c "import json,sys; print(','.join(repr(g) for g in json.load(open(sys.argv[1]))[sys.argv[2]]))" "$gains" "$1"; }
departure=$(joined departure_gains) oracle=$(joined oracle_gains)
