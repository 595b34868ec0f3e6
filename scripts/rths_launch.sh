#!/usr/bin/env bash
# Run the virtual RTHS as ROS 2 nodes, record every message to one MCAP file, print a summary.
#
# Usage: scripts/rths_launch.sh [OPTIONS]
#
#   --duration S        lab time to simulate [s] (default: clock.duration of the
#                       configuration, 60 s)
#   --config YAML       parameter file layered over config/default.yaml; repeat to layer
#                       more (default: config/default.yaml alone)
#   --seed N            seed of the waves and the sensor noise (default: 1)
#   --mode M            lockstep: as fast as the machine allows, deterministic; realtime:
#                       each 2 ms step paced to the wall clock, overruns recorded
#                       (default: lockstep)
#   --out RUN.mcap      recording to write (default: runs/rths_<date>_<time>.mcap); the
#                       nodes' logs and the merged parameter file go to RUN_logs/
#   --force             overwrite --out if it exists (default: refuse)
#   --composed          the six nodes in one process, the loop topics passed within it
#                       (default: six processes, one per node)
#   --dds               with --composed: carry the loop topics through Fast DDS instead
#   --host-target       two processes, as a lab splits the rig: the target (clock, body,
#                       rate transition, actuator, recorder) and the host (mooring)
#   --side target|host  one of those two, for a split over two machines: start
#                       `--side host` on the host, then `--side target` (which records and
#                       prints the summary), with the same configuration, seed and
#                       ROS_DOMAIN_ID, and ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET (or
#                       ROS_STATIC_PEERS) on both
#   --rt-priority P     run every node under SCHED_FIFO at priority P (1-99; needs root or
#                       CAP_SYS_NICE), as a rig's control loop runs (default: off)
#   -h, --help          show this text
#
# Everything is checked before any node starts: a mistake is one line naming it (exit 2),
# and nothing is created.  The first run after a fresh clone compiles the numerical kernels
# while the nodes start (10-40 s).  Ctrl-C (or SIGTERM) stops every node cleanly and keeps
# the recording; if this script itself is killed, each node notices (PR_SET_PDEATHSIG) and
# shuts down, so no process is left behind.  Exit status: 0 completed, 1 fault, 3 safe stop,
# 2 refused, 130 interrupted.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${RTHS_VENV:-$root/.venv}
py="$venv/bin/python"
target_nodes=clock,wec_body,rate_transition,actuator,recorder
layout=six
dds=0
priority=()

out="runs/rths_$(date +%Y%m%d_%H%M%S).mcap"
pass=()
need_value() { [ "$2" -ge 2 ] || { echo "rths_launch: $1 needs a value (see --help)" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --out) need_value "$1" $#; out="$2"; shift 2 ;;
    --force) pass+=(--force); shift ;;
    --duration|--config|--seed|--mode) need_value "$1" $#; pass+=("$1" "$2"); shift 2 ;;
    --composed) layout=composed; shift ;;
    --dds) dds=1; shift ;;
    --rt-priority)
      need_value "$1" $#
      if ! [[ "$2" =~ ^[0-9]+$ ]] || [ "$2" -lt 1 ] || [ "$2" -gt 99 ]; then
        echo "rths_launch: --rt-priority takes a priority from 1 to 99, not '$2'" >&2; exit 2
      fi
      priority=(chrt --fifo "$2"); shift 2 ;;
    --host-target) layout=host-target; shift ;;
    --side)
      need_value "$1" $#
      case "$2" in
        target|host) layout=$2; shift 2 ;;
        *) echo "rths_launch: --side takes target or host, not '$2'" >&2; exit 2 ;;
      esac ;;
    -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
    *) echo "rths_launch: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ $dds = 1 ] && [ $layout != composed ]; then
  echo "rths_launch: --dds applies to --composed only" >&2; exit 2
fi
if [ ${#priority[@]} -gt 0 ] && ! "${priority[@]}" true 2>/dev/null; then
  echo "rths_launch: cannot run under SCHED_FIFO here (${priority[*]}: needs root or" \
       "CAP_SYS_NICE); start without --rt-priority" >&2; exit 2
fi
# Set up (or check, about a second) everything the run needs; tests skip this.
if [ "${RTHS_SKIP_SETUP:-0}" != 1 ]; then
  bash "$root/scripts/setup_env.sh" || exit 1
fi
# Check the command line, the configuration and the output before anything is created.
rundir="${out%.mcap}_logs"
params="$rundir/parameters.yaml"
"$py" -m rths_nodes.cli.launch "${pass[@]}" --out "$out" --logs "$rundir" || exit 2

export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}
export AMENT_PREFIX_PATH=${AMENT_PREFIX_PATH:-$venv}
export PYTHONUNBUFFERED=1
export RTHS_NODE_EXITS="$rundir/node_exits"     # "NODE HOW" of every node that ended early
rm -f "$RTHS_NODE_EXITS"

declare -A pids=()
stop_all() {
  local sig=$1
  for n in "${!pids[@]}"; do kill "-$sig" "${pids[$n]}" 2>/dev/null; done
}
wait_all() {   # wait up to $1 seconds for every node to exit
  local deadline=$(( $(date +%s) + $1 ))
  for n in "${!pids[@]}"; do
    while kill -0 "${pids[$n]}" 2>/dev/null; do
      [ "$(date +%s)" -ge "$deadline" ] && return 1
      sleep 0.05
    done
  done
  return 0
}
interrupted=0
on_signal() {   # on_signal INT|TERM: pass the signal on to every node, keep the recording
  interrupted=1
  echo "rths_launch: stopping every node on SIG$1 (recording is kept)" >&2
  stop_all "$1"
  wait_all 10 || stop_all KILL
}
trap 'on_signal INT' INT
trap 'on_signal TERM' TERM

echo "rths_launch: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, logs in $rundir" >&2
echo "rths_launch: starting the nodes (the first run after a fresh clone compiles their" \
     "kernels first: 10-40 s)" >&2
start_node() {   # start_node NAME EXECUTABLE [ARGS...]: one process, logged to NAME.log
  local name=$1; shift
  "${priority[@]}" "$@" >"$rundir/$name.log" 2>&1 &
  pids[$name]=$!
}
lib="$venv/lib/rths_nodes"
case $layout in
  six)
    for n in recorder mooring actuator rate_transition wec_body clock; do
      start_node $n "$lib/$n" --ros-args -r "__node:=$n" --params-file "$params"
    done ;;
  composed)
    dds_arg=(); [ $dds = 1 ] && dds_arg=(--dds)
    start_node clock "$lib/composed" "${dds_arg[@]}" --ros-args --params-file "$params" ;;
  host-target|host|target)
    if [ $layout != target ]; then
      start_node mooring "$lib/mooring" --ros-args -r "__node:=mooring" --params-file "$params"
    fi
    if [ $layout != host ]; then
      start_node clock "$lib/composed" --nodes "$target_nodes" --ros-args \
        --params-file "$params"
    fi
    [ $layout = host ] && echo "rths_launch: host side up; waiting for the target" >&2 ;;
esac
# the process that knows when the run is over: the clock's (the host side: the mooring's)
main=clock
[ $layout = host ] && main=mooring
if [ $layout != host ]; then   # echo the clock's progress lines while it runs
  tail --pid="${pids[clock]}" -n +1 -F "$rundir/clock.log" 2>/dev/null |
    sed -u -n -e 's/.*\]: progress: /rths_launch: /p' \
              -e 's/.*\]: all participants ready; /rths_launch: every node ready; /p' >&2 &
fi

# Wait for the end of the run (or for an interrupt), noticing any node that fails before it
# (a node that ends with exit status 0 has seen the run's end).
declare -A died=()
how_it_ended() {   # how_it_ended STATUS: "exit status N" or "killed by signal N (SIGNAME)"
  if [ "$1" -gt 128 ]; then echo "killed by signal $(( $1 - 128 )) (SIG$(kill -l "$1"))"
  else echo "exit status $1"; fi
}
while kill -0 "${pids[$main]}" 2>/dev/null && [ $interrupted = 0 ]; do
  for n in "${!pids[@]}"; do
    if [ "$n" != "$main" ] && [ -z "${died[$n]:-}" ] && ! kill -0 "${pids[$n]}" 2>/dev/null; then
      wait "${pids[$n]}" 2>/dev/null; status=$?
      died[$n]=$(how_it_ended $status)
      [ $status = 0 ] && continue
      echo "rths_launch: $n ended during the run (${died[$n]}); stopping the run" >&2
      echo "$n ${died[$n]}" >> "$RTHS_NODE_EXITS"     # the clock reads it on SIGUSR1
      [ -n "${pids[clock]:-}" ] && kill -USR1 "${pids[clock]}" 2>/dev/null
    fi
  done
  sleep 0.1
done
wait "${pids[$main]}" 2>/dev/null; clock_status=$?
if [ $interrupted = 0 ]; then
  wait_all 10 || { echo "rths_launch: nodes still running after the end; stopping them" >&2
                   stop_all INT; wait_all 5 || stop_all KILL; }
fi
for n in "${!pids[@]}"; do
  if grep -q -E "Traceback|configuration error" "$rundir/$n.log"; then
    echo "rths_launch: $n reported an error (last lines of $rundir/$n.log):" >&2
    tail -5 "$rundir/$n.log" >&2
  fi
done
if [ $layout = host ]; then
  echo "rths_launch: host side done; the target records the run and prints its summary" >&2
  [ $interrupted = 1 ] && exit 130
  exit $clock_status
fi
"$py" -m rths_nodes.cli.summary "$out"
summary_status=$?
for n in "${!died[@]}"; do
  [ "${died[$n]}" = "exit status 0" ] && continue
  echo "rths_launch: the run ended because $n's process ended (${died[$n]})" >&2
done
[ $interrupted = 1 ] && exit 130
[ $summary_status -ne 0 ] && exit $summary_status
exit $clock_status
