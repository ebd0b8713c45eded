//! `bag_recorder`: the recorder node (`bag_io::record`).

fn main() {
    bag_io::record::main();
}
