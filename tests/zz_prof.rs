use hd2::device::{DeviceData, DeviceModel, update};
#[test]
fn prof() {
    let dev = DeviceModel::hd2().unwrap();
    let mut q = dev.home().unwrap().to_vec();
    let mut d = DeviceData::new(&dev);
    let t = std::time::Instant::now();
    for k in 0..3_000_000 {
        q[0] = 1e-7 * (k % 100) as f64 - 0.46;
        update(&dev, &mut d, &q).unwrap();
    }
    eprintln!("update {:.3} us", t.elapsed().as_secs_f64() / 3e6 * 1e6);
}
