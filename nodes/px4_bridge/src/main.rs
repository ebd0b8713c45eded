//! `px4_bridge`: the node set's side of PX4 over uXRCE-DDS (`px4_bridge::node`), run by the
//! bridges' host (`flight_bridge::host`: the free-running ticks and offboard stream at
//! `offboard_rate_hz`, a land request while flying).

fn main() {
    flight_bridge::host::run::<px4_bridge::Px4Bridge>()
}
