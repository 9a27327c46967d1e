#!/usr/bin/env bash
# The privileged-perception variants of the README's table (each: bash ../privileged.sh NAME SECONDS FLAGS).
set -euo pipefail
p=$(dirname "$0")/../privileged.sh
bash "$p" priv2_h1_enc60 2.0 --scan-history 1 --encounter-prob 0.6 --drifting-prob 0.2
bash "$p" priv2_h1_enc100 2.0 --scan-history 1 --encounter-prob 1.0 --drifting-prob 0.3
bash "$p" priv2_h1_enc60_256 2.0 --scan-history 1 --encounter-prob 0.6 --drifting-prob 0.2 --hidden '[256,256]'
bash "$p" priv2_enc100_ask 2.0 --scan-history 1 --encounter-prob 1.0 --drifting-prob 0.3 --ask-always true
bash "$p" priv2_enc100_4x 2.0 --scan-history 1 --encounter-prob 1.0 --drifting-prob 0.3 --total-steps 6144000
bash "$p" priv2_enc100_tgt50 2.0 --scan-history 1 --encounter-prob 1.0 --drifting-prob 0.3 --target-update-every 50
bash "$p" priv2_enc100_polyak 2.0 --scan-history 1 --encounter-prob 1.0 --drifting-prob 0.3 --target-update-every 1 --tau 0.01
# The second history row holds the vehicle's surge speed, yaw rate, the bearing of its
# temporary waypoint, has_temp, active and the ticks since the gate closed (its own state).
JAXNAV_PRIVILEGED_STATE=1 bash "$p" privstate_enc100 2.0 --scan-history 2 --encounter-prob 1.0 --drifting-prob 0.3
