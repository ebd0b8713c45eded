//! `mavlink_bridge`: the node set's side of an ArduPilot over MAVLink
//! (`mavlink_bridge::node`), run by the bridges' host (`flight_bridge::host`: the
//! free-running ticks at `rate_hz` and our heartbeat at 1 Hz).

fn main() {
    flight_bridge::host::run::<mavlink_bridge::MavlinkBridge>()
}
