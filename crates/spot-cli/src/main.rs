//! The `spot` command line.
fn main() {
    println!("spot {}", env!("CARGO_PKG_VERSION"));
}
