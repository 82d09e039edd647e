#!/usr/bin/env bash
# Runs over MPI ranks (the `mpi` build under mpirun, issue 24), on this machine's two
# cores with --oversubscribe:
# 1. on 2 and 3 ranks the erfc transient (explicit and implicit heat), the Stefan
#    problem and the hydrostatic column, and on 2 the dam break and the Al pour
#    (inflow and air), give the same bits as `run --split` on as many ranks (the same decomposition over threads, which
#    tests/ranks.rs checks against one rank), the dam break keeps its front within
#    its validation's bounds, and the 3-D hydrostatic column and the Sn 2-D section
#    (its report, on 2 and 3 ranks) keep one process's;
# 2. a run on 2 ranks interrupted by SIGINT writes a piece of checkpoint a rank, and
#    resumed on 2 ranks (each reading its own piece) ends with the same bits as the
#    run that went through; SIGINT to mpirun stops the run with a checkpoint too;
# 3. a particle that leaves the domain on one rank stops every rank with the
#    diagnosis and a checkpoint of the last good step.
# Installs OpenMPI and libclang (scripts/setup.sh with MPSCAST_MPI=1) when missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
MPSCAST_MPI=1 bash scripts/setup.sh
# one binary: started without a launcher it is one process, and `--split` works
cargo build --release -q --features mpi --target-dir target/mpi
mpi=target/mpi/release/mpscast
plain=$mpi
as_root=()
[ "$(id -u)" -eq 0 ] && as_root=(--allow-run-as-root)
mpirun_n() { local n=$1; shift; timeout 300 mpirun "${as_root[@]}" --oversubscribe -np "$n" "$@"; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export MPSCAST_LOG=warn
failed=0
fail() { echo "FAIL: $*" >&2; failed=1; }
# the data of a result's variables, every digit of every double
data() { ncdump -p 9,17 -v "$2" "$1" | sed -n '/^data:/,$p'; }
vars=time,position,velocity,temperature,enthalpy,solid_fraction,kind
# waits (10 s at most) for a run's first frame, the file $1
started() { for _ in $(seq 1 200); do [ -f "$1" ] && return; sleep 0.05; done; }

for case in conduction_1d stefan_sn conduction_1d_implicit; do
  file=$case set=()
  # implicit heat at Δt 0.5 s, 53 × the explicit limit
  [ "$case" = conduction_1d_implicit ] && file=conduction_1d \
    set=(--set stages[0].thermal_step.scheme=implicit --set time.dt_max=0.5)
  for n in 2 3; do
    "$plain" run "configs/validation/$file.yaml" --out "$work/$case.split$n" --split "$n" "${set[@]}" >/dev/null 2>&1 \
      || fail "$case: --split $n did not run"
    mpirun_n "$n" "$mpi" run "configs/validation/$file.yaml" --out "$work/$case.mpi$n" "${set[@]}" >/dev/null 2>"$work/err" \
      || { cat "$work/err" >&2; fail "$case: mpirun -np $n did not run"; continue; }
    if cmp -s <(data "$work/$case.split$n/result.nc" $vars) <(data "$work/$case.mpi$n/result.nc" $vars); then
      echo "ok: $case on $n MPI ranks: the same bits as --split $n"
    else
      fail "$case on $n MPI ranks differs from --split $n"
    fi
  done
done

# the flow: the hydrostatic column for 1 s and the dam break, each the same bits as
# --split; the dam break's front within its validation's bounds
for n in 2 3; do
  for case in hydrostatic_2d dam_break_2d; do
    [ "$case" = dam_break_2d ] && [ "$n" = 3 ] && continue
    set_end=(); [ "$case" = hydrostatic_2d ] && set_end=(--set time.end=1.0)
    "$plain" run "configs/validation/$case.yaml" --out "$work/$case.split$n" --split "$n" "${set_end[@]}" >/dev/null 2>&1 \
      || fail "$case: --split $n did not run"
    mpirun_n "$n" "$mpi" run "configs/validation/$case.yaml" --out "$work/$case.mpi$n" "${set_end[@]}" >/dev/null 2>"$work/err" \
      || { cat "$work/err" >&2; fail "$case: mpirun -np $n did not run"; continue; }
    if cmp -s <(data "$work/$case.split$n/result.nc" $vars,pressure) <(data "$work/$case.mpi$n/result.nc" $vars,pressure); then
      echo "ok: $case on $n MPI ranks: the same bits as --split $n"
    else
      fail "$case on $n MPI ranks differs from --split $n"
    fi
  done
done
# the Al pour for 0.5 s (inflow, flow, air, heat): the same bits as --split 2
pour=configs/al_pour_fast_2d.yaml
"$plain" run "$pour" --out "$work/pour.split2" --split 2 --set time.end=0.5 >/dev/null 2>&1 || fail "the pour: --split 2 did not run"
mpirun_n 2 "$mpi" run "$pour" --out "$work/pour.mpi2" --set time.end=0.5 >/dev/null 2>"$work/err" \
  || { cat "$work/err" >&2; fail "the pour: mpirun -np 2 did not run"; }
if cmp -s <(data "$work/pour.split2/result.nc" $vars) <(data "$work/pour.mpi2/result.nc" $vars); then
  echo "ok: the Al pour on 2 MPI ranks: the same bits as --split 2"
else
  fail "the Al pour on 2 MPI ranks differs from --split 2"
fi
python3 - "$work/dam_break_2d.mpi2/summary.json" <<'PY' || fail "the dam break's front on 2 MPI ranks"
import json, sys
p = json.load(open(sys.argv[1]))["stages"]["probe_surge_front"]["clock_offset"]
off, e = p["offset_T"], p["max_error_relative"]
print(f"dam break on 2 MPI ranks: clock offset {off} (bound 0.267), front within {100 * e:.2f} % after it (bound 3 %)")
sys.exit(0 if off <= 0.267 and e < 0.03 else 1)
PY

# the 3-D hydrostatic column for 0.5 s on 2 MPI ranks against one process: positions
# within 1e-9 m (measured: 1.6e-12 m)
hyd=configs/validation/hydrostatic_3d.yaml
"$plain" run "$hyd" --out "$work/h3.one" --set time.end=0.5 >/dev/null 2>&1 || fail "hydrostatic_3d on one process"
mpirun_n 2 "$mpi" run "$hyd" --out "$work/h3.mpi2" --set time.end=0.5 >/dev/null 2>"$work/err" \
  || { cat "$work/err" >&2; fail "hydrostatic_3d on 2 MPI ranks"; }
python3 - <(data "$work/h3.one/result.nc" position) <(data "$work/h3.mpi2/result.nc" position) <<'PY' \
  || fail "hydrostatic_3d on 2 MPI ranks: positions"
import re, sys
num = re.compile(r"-?\d+\.?\d*(?:e[-+]?\d+)?")
def values(path):
    text = open(path).read().split("position =", 1)[1]
    return [float(x) for x in num.findall(text)]
a, b = values(sys.argv[1]), values(sys.argv[2])
assert len(a) == len(b) and len(a) > 1000, (len(a), len(b))
worst = max(abs(x - y) for x, y in zip(a, b))
print(f"hydrostatic_3d on 2 MPI ranks: positions within {worst:.2e} m of one process (bound 1e-9)")
sys.exit(0 if worst < 1e-9 else 1)
PY

# the Sn 2-D section (flow, air, heat and freezing) on 2 and 3 MPI ranks against one
# process: the report's volumes within 0.5 % of the
# deficit, the freezing time within 0.1 %
"$plain" run configs/sn_bridging_2d.yaml --out "$work/sn.one" >/dev/null 2>&1 || fail "the Sn section on one process"
"$plain" report "$work/sn.one/result.nc" --json >"$work/sn.one.json" 2>/dev/null || fail "report, one process"
for n in 2 3; do
mpirun_n "$n" "$mpi" run configs/sn_bridging_2d.yaml --out "$work/sn.mpi$n" >/dev/null 2>"$work/err" \
  || { cat "$work/err" >&2; fail "the Sn section on $n MPI ranks"; }
"$plain" report "$work/sn.mpi$n/result.nc" --json >"$work/sn.mpi$n.json" 2>/dev/null || fail "report, $n ranks"
python3 - "$work/sn.one.json" "$work/sn.mpi$n.json" "$n" <<'PY' || fail "the Sn section's report on $n MPI ranks"
import json, sys
n = sys.argv[3]
a, b = (json.load(open(p)) for p in sys.argv[1:3])
deficit = a["balance"]["expected_deficit"]
worst = 0.0
for key in ("cavity_volume", "dispersed_volume", "particle_deficit"):
    worst = max(worst, abs(a["balance"][key] - b["balance"][key]) / deficit)
worst = max(worst, abs(a["pipe"]["volume"] - b["pipe"]["volume"]) / deficit)
ft = abs(a["freezing_time"] - b["freezing_time"]) / a["freezing_time"]
print(f"Sn section on {n} MPI ranks: volumes within {100 * worst:.3f} % of the deficit (bound 0.5 %), freezing time within {100 * ft:.4f} % (bound 0.1 %)")
sys.exit(0 if worst <= 0.005 and ft <= 0.001 else 1)
PY
done

# 2. SIGINT and resume on 2 ranks
case=configs/validation/stefan_sn.yaml
mpirun_n 2 "$mpi" run "$case" --out "$work/whole" >/dev/null 2>&1 || fail "the whole run on 2 ranks"
mpirun_n 2 "$mpi" run "$case" --out "$work/cut" >/dev/null 2>"$work/cut.err" &
launcher=$!
# interrupt once the run has stepped for a while: every rank gets SIGINT, as from a
# scheduler's signal to a job's tasks
started "$work/cut/result.nc"
sleep 1.5
pkill -INT -f "^$mpi run $case --out $work/cut" || true
wait "$launcher" && fail "the interrupted run exited 0" || true
grep -q "interrupted" "$work/cut.err" || { cat "$work/cut.err" >&2; fail "no interruption reported"; }
grep -q "mpirun -np 2 mpscast resume" "$work/cut.err" || { cat "$work/cut.err" >&2; fail "no resume over 2 ranks suggested"; }
ck=$(ls "$work"/cut/checkpoints/*.ckpt | tail -1)
# each rank wrote its rows as its piece, the first the manifest (with the split)
[ -f "$ck.rank0" ] && [ -f "$ck.rank1" ] || fail "no piece a rank beside $ck"
"$plain" checkpoint info "$ck" >"$work/info" && grep -q "2 pieces" "$work/info" || fail "checkpoint info does not tell of the pieces"
mpirun_n 2 "$mpi" resume "$ck" >/dev/null 2>"$work/err" || { cat "$work/err" >&2; fail "the resume on 2 ranks"; }
if cmp -s <(data "$work/whole/result.nc" $vars) <(data "$work/cut/result.nc" $vars); then
  echo "ok: interrupted at $(basename "$ck") and resumed on 2 ranks: the same bits"
else
  fail "the resumed run on 2 ranks differs from the whole one"
fi

# SIGINT to mpirun itself, which passes it on to the ranks: the run stops after its
# step with a checkpoint that reads
hyd3=configs/validation/hydrostatic_3d.yaml
timeout 300 mpirun "${as_root[@]}" --oversubscribe -np 2 "$mpi" run "$hyd3" --out "$work/launcher" >/dev/null 2>"$work/launcher.err" &
launcher=$!
started "$work/launcher/result.nc"
sleep 2
kill -INT "$launcher"
wait "$launcher" && fail "the run interrupted through mpirun exited 0" || true
if grep -q "interrupted at step" "$work/launcher.err"; then
  ck=$(ls "$work"/launcher/checkpoints/*.ckpt | tail -1)
  "$plain" checkpoint info "$ck" >"$work/info" && grep -q "2 pieces" "$work/info" \
    && echo "ok: SIGINT to mpirun: $(grep -o 'interrupted at step [0-9]*' "$work/launcher.err"), a checkpoint in 2 pieces" \
    || fail "SIGINT to mpirun: the checkpoint does not read"
else
  cat "$work/launcher.err" >&2; fail "SIGINT to mpirun: no interruption reported"
fi

# 3. one rank's particle leaves the domain
cat > "$work/falling.yaml" <<'YAML'
name: a tin block falling out of the domain
dimension: 2
r0: 0.001
materials:
  tin: {density: 7157, conductivity: {liquid: 30, solid: 60}, specific_heat: {liquid: 250, solid: 240}, latent_heat: 59200, solidus: 505.08, liquidus: 505.08}
regions:
  - {material: tin, kind: liquid, temperature: 700, shape: {box: {min: [0, 0.02], max: [0.01, 0.04]}}}
domain: {min: [-0.01, -0.05], max: [0.02, 0.05]}
gravity: [0, -9.81]
time: {end: 0.2, dt_max: 0.002}
stages:
  - ballistic_motion: {}
  - thermal_step: {}
output: {every: 0.02}
YAML
if mpirun_n 2 "$mpi" run "$work/falling.yaml" --out "$work/fall" >/dev/null 2>"$work/fall.err"; then
  fail "the falling block's run exited 0"
fi
grep -q "left the domain" "$work/fall.err" || { cat "$work/fall.err" >&2; fail "no diagnosis"; }
ck=$(ls "$work"/fall/checkpoints/*.ckpt | tail -1)
"$plain" checkpoint info "$ck" >/dev/null || fail "the last good step's checkpoint does not read"
echo "ok: a particle leaving one rank's box stopped both ranks: $(grep -o 'particles left the domain[^(]*' "$work/fall.err" | head -1)"

[ "$failed" = 0 ] && echo "mpi: all passed" || { echo "mpi: FAILED" >&2; exit 1; }
