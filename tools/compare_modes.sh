#!/bin/bash
# The same missions in lockstep and over UDP at 10x and 1x (issue 9): prints,
# per run, completed, path rms, UAV rms, path max, UAV max, landing offsets
# and the least obstacle clearance, from `tandem sim --json`.
#   tools/compare_modes.sh [MISSION ...]   (default: 4.1.1 Vmax 0.65, 4.1.2, 4.3.2)
# The 1x runs take the missions' real time (about 4 minutes for the three).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
missions=("$@")
[ ${#missions[@]} -eq 0 ] && missions=(thesis_4_1_1_vmax065 thesis_4_1_2 thesis_4_3_2)
out=$(mktemp -d)
for m in "${missions[@]}"; do
    for mode in "--lockstep" "--speedup 10" "--speedup 1"; do
        # shellcheck disable=SC2086
        json=$(./target/release/tandem sim "missions/${m%.toml}.toml" $mode --json \
            --out "$out/${m%.toml}$(echo $mode | tr -d ' -')" 2>/dev/null)
        echo "${m%.toml} $mode $(echo "$json" | python3 -c 'import json,sys
d=json.load(sys.stdin)
f=lambda k: "none" if d[k] is None else round(d[k],4)  # null: not measured
print(d["completed"], f("path_error_rms_m"), f("uav_formation_error_rms_m"),
      f("path_error_max_m"), f("uav_formation_error_max_m"),
      [round(l["offset_m"],3) for l in d["landings"]], d["min_obstacle_clearance_m"])')"
    done
done
rm -rf "$out"
