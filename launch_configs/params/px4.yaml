# The flight-stack set-up that PX4's side (sim_plant interface:=px4) and ours (px4_bridge)
# share: where the arena lies in PX4's local NED frame, and the take-off altitude.
/**:
  ros__parameters:
    # The arena's corner 12 m north and 7.5 m west of the EKF origin, its x axis heading
    # 1.2 rad (69 deg) east of north: every conversion is exercised.
    arena_pose:
      origin_ned: [12.0, -7.5, 0.0]
      x_heading: 1.2
    # PX4's MIS_TAKEOFF_ALT and the supervisor's take-off altitude: the planner's cruise altitude.
    px4:
      takeoff_alt: 1.6
      # No RC and no ground station: PX4 arms only with stick input disabled and no
      # data-link-loss action (COM_RC_IN_MODE 4, NAV_DLL_ACT 0; set them on a real vehicle).
      com_rc_in_mode: 4
      nav_dll_act: 0
    supervisor:
      takeoff_altitude: 1.6
# The emulated PX4 is SITL instance 1 (MAV_SYS_ID 2), as a second vehicle would be: the
# bridge addresses its commands to the system_id PX4's vehicle_status reports.
sim_plant:
  ros__parameters:
    px4_system_id: 2
