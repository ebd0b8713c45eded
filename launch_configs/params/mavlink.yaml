# The MAVLink set-up that the autopilot's side (sim_plant interface:=mavlink) and ours
# (mavlink_bridge) share: the link, where the arena lies in the autopilot's local NED frame,
# and the take-off altitude (MAV_CMD_NAV_TAKEOFF's, the planner's cruise altitude).
/**:
  ros__parameters:
    arena_pose:
      origin_ned: [-4.0, 6.0, 0.0]
      x_heading: -0.4
    supervisor:
      takeoff_altitude: 1.6
# The autopilot sends to the bridge's port (as ArduPilot SITL's --out udp:HOST:PORT does).
# The emulated ArduPilot is system 3 (SYSID_THISMAV): the bridge takes its ids from the
# first autopilot heartbeat it hears.
sim_plant:
  ros__parameters:
    mavlink_url: udpout:127.0.0.1:14550
    mavlink_system_id: 3
mavlink_bridge:
  ros__parameters:
    mavlink_url: udpin:127.0.0.1:14550
