//! `sim_plant`: the simulated world as a node (`pipeline::plant::node`: its loop owns the
//! game's step clock).

fn main() {
    pipeline::plant::node::run()
}
