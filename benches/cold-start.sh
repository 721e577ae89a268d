#!/usr/bin/env bash
# The README's cold start for two commits, alternated: each run builds one
# commit with `cargo build --release` (cargo's default jobs) in a fresh
# target directory, then the other (which goes first alternates from run to
# run), and records the CPU time (user + sys) and the wall time. The
# registry is fetched first, so downloads are not timed. Prints every run,
# then the best, the sum and the median of each commit and their ratios
# (new against old).
#
#   benches/cold-start.sh OLD NEW [RUNS]     # RUNS defaults to 5
#   benches/cold-start.sh ccc1b14 HEAD       # issue 14's cold start
#
# Builds run one at a time. Keep the machine otherwise idle; on a shared
# machine only ratios from one sitting compare.
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
fi
old=$1
new=$2
runs=${3:-5}
repo=$(git rev-parse --show-toplevel)
work=$(mktemp -d)
cleanup() {
    git -C "$repo" worktree remove --force "$work/old" 2>/dev/null || true
    git -C "$repo" worktree remove --force "$work/new" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
git -C "$repo" worktree add --quiet --detach "$work/old" "$old"
git -C "$repo" worktree add --quiet --detach "$work/new" "$new"
for side in old new; do
    (cd "$work/$side" && cargo fetch --quiet)
done
echo "run commit cpu_s wall_s"
TIMEFORMAT='%U %S %R'
for i in $(seq 1 "$runs"); do
    # Which commit goes first alternates too (new, old; old, new; …).
    order="new old"
    if [ $((i % 2)) -eq 0 ]; then order="old new"; fi
    for side in $order; do
        rm -rf "$work/target-$side"
        t=$( { time (cd "$work/$side" && CARGO_TARGET_DIR="$work/target-$side" \
            cargo build --release --quiet >/dev/null 2>&1); } 2>&1 )
        read -r user sys wall <<<"$t"
        echo "$i $side $(awk -v u="$user" -v s="$sys" 'BEGIN { printf "%.1f", u + s }') $wall" |
            tee -a "$work/runs"
    done
done
awk -v old="$old" -v new="$new" '
    { cpu[$2] = cpu[$2] " " $3 }
    function summary(list,    a, n, i, j, t, best, sum, med) {
        n = split(list, a, " ")
        for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++) if (a[j] < a[i]) { t = a[i]; a[i] = a[j]; a[j] = t }
        for (i = 1; i <= n; i++) sum += a[i]
        best = a[1]
        med = (n % 2) ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2
        return best " " sum " " med
    }
    END {
        split(summary(cpu["new"]), b, " ")
        split(summary(cpu["old"]), a, " ")
        printf "CPU-s        %12s %12s  change\n", new, old
        printf "best         %12.1f %12.1f  %+.1f %%\n", b[1], a[1], 100 * (b[1] / a[1] - 1)
        printf "sum          %12.1f %12.1f  %+.1f %%\n", b[2], a[2], 100 * (b[2] / a[2] - 1)
        printf "median       %12.1f %12.1f  %+.1f %%\n", b[3], a[3], 100 * (b[3] / a[3] - 1)
    }' "$work/runs"
