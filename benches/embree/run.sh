#!/usr/bin/env bash
# neumann's BVH against Embree 3 on the same spheres and rays, one thread, closest hit.
#
#   benches/embree/run.sh [ROUNDS] [SPHERE COUNTS]      e.g. run.sh 5 8,64,1024,16384
#
# Installs Debian's libembree-dev if its header is missing (needs root), builds peer.cpp,
# has `neumann bench --export` write each scene's spheres, rays and closest hits, then
# times neumann (`bench`, packet and wide layouts) and Embree (rtcIntersect8 and
# rtcIntersect1) in alternating rounds and prints the medians side by side. Not part of
# the default build or of CI.
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-5}
sizes=${2:-8,64,1024,16384}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

if [ ! -e /usr/include/embree3/rtcore.h ]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y libembree-dev >/dev/null
fi
g++ -O3 -march=native -std=c++17 benches/embree/peer.cpp -lembree3 -o "$work/peer"
cargo build --release --quiet
neumann=target/release/neumann
files=()
for n in ${sizes//,/ }; do files+=("$work/exp/spheres-$n.bin"); done

for r in $(seq "$rounds"); do
    "$neumann" bench --spheres "$sizes" --planes 0 --kernel closest --seconds 8 \
        --export "$work/exp" | grep '^closest' >>"$work/neumann.txt"
    "$work/peer" 2 "${files[@]}" | tail -n +2 >>"$work/embree.txt"
done

python3 - "$work" "$rounds" <<'PY'
import statistics as st, sys
work, rounds = sys.argv[1], int(sys.argv[2])
med = lambda xs: st.median(xs)
nm, em = {}, {}
for line in open(f"{work}/neumann.txt"):
    f = line.split()
    nm.setdefault(int(f[2]), []).append((f[1], float(f[5]), float(f[6])))
for line in open(f"{work}/embree.txt"):
    f = line.split()
    em.setdefault(int(f[0]), []).append((float(f[1]), float(f[2]), float(f[3]), int(f[4]), int(f[5])))
print(f"# 1 thread, random rays, closest hit, no planes; medians of {rounds} alternating rounds, Mrays/s")
print("| spheres | neumann accel | neumann packet | neumann wide | Embree rtcIntersect8 | Embree rtcIntersect1 | Embree build ms | rays where Embree's sphere differs |")
print("|---:|---|---:|---:|---:|---:|---:|---:|")
for n in sorted(nm):
    a = nm[n]; e = em[n]
    print(f"| {n:,} | {a[0][0]} | {med(x[1] for x in a):.2f} | {med(x[2] for x in a):.2f} | "
          f"{med(x[2] for x in e):.2f} | {med(x[1] for x in e):.2f} | {med(x[0] for x in e):.1f} | "
          f"{max(x[3] for x in e)} of {e[0][4]:,} |")
PY
