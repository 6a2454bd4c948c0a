#!/usr/bin/env bash
# An SROS2 keystore for the rpp_control nodes: one enclave per node (/rpp_controller,
# /rpp_sim, /rpp_record, /rpp_view), one for `ros2 launch` itself (/rpp_launch) and two for people's tools (/operator: setpoints and
# parameters; /observer: read only), each with exactly the permissions of
# launch_scripts/config/sros2_policy.xml, for ROS_DOMAIN_ID (default 0: the domain is baked
# into the permissions). Needs `ros2 security` (a sourced ROS 2 Jazzy, or ../shared/ros2-jazzy).
#
#   launch_scripts/make_keystore.sh KEYSTORE_DIR [ENCLAVE...]
#   export ROS_SECURITY_KEYSTORE=KEYSTORE_DIR ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ $# -lt 1 ]; then
  echo "usage: $0 KEYSTORE_DIR [ENCLAVE...]   (default enclaves: /rpp_controller /rpp_sim /rpp_record /rpp_view /rpp_launch /operator /observer)" >&2
  exit 2
fi
ks="$1"; shift
enclaves=("$@")
[ ${#enclaves[@]} -gt 0 ] || enclaves=(/rpp_controller /rpp_sim /rpp_record /rpp_view /rpp_launch /operator /observer)
domain="${ROS_DOMAIN_ID:-0}"
# Cyclone DDS (rmw_cyclonedds_cpp) cannot parse a governance document whose domain is above
# 230 ("Can not parse governance file", code 137) and creates no secured participant at all
if ! [[ "$domain" =~ ^[0-9]+$ ]] || [ "$domain" -gt 230 ]; then
  echo "$0: ROS_DOMAIN_ID=$domain: the governance needs a domain in 0..230 (Cyclone DDS refuses a governance file naming a higher one)" >&2
  exit 2
fi
if ! command -v ros2 >/dev/null 2>&1; then
  bundle="$here/../../shared/ros2-jazzy/env.sh"
  if [ -f "$bundle" ]; then
    # shellcheck disable=SC1090
    source "$bundle"
  else
    echo "$0: no ros2 on PATH and no $bundle: source a ROS 2 Jazzy first" >&2
    exit 2
  fi
fi
policy="$here/config/sros2_policy.xml"
[ -d "$ks" ] || ros2 security create_keystore "$ks" >/dev/null
for e in "${enclaves[@]}"; do
  ros2 security create_enclave "$ks" "$e" >/dev/null
  ros2 security create_permission "$ks" "$e" "$policy" >/dev/null
  echo "enclave $e: $ks/enclaves${e}"
done
echo "domain $domain; use: export ROS_SECURITY_KEYSTORE=$ks ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce"
