// A CHAI3D-style haptic device class on hd2's C API: open() builds the device and its servo,
// getPosition()/getRotation() run the closed-chain FK from the encoders, setForceAndTorque()
// renders a wrench as motor torques at that configuration (hd2_servo_render: no second FK).
// The encoders and the motor amplifier are simulated here (a real driver reads and writes its
// hardware in readEncoders() and writeMotorTorques()).
//
//   c++ -std=c++17 chai3d_device.cpp $(pkg-config --cflags --libs hd2) -o chai3d_device
//   ./chai3d_device [device.toml] [steps]
//
// Each cycle is what a CHAI3D haptic thread does: read the pose, compute a force (here a
// virtual spring to the home point), send it. Prints "step K pose <16> tau <n>" as
// examples/c/servo_loop.c does, for the tests to compare with Python.
#include <hd2.h>

#include <array>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

// Turns a failed status into an exception carrying hd2's message.
void check(hd2_status s, const char *what) {
  if (s != HD2_OK)
    throw std::runtime_error(std::string(what) + ": " + hd2_status_name(s) + ": " + hd2_last_error());
}

struct DeviceDeleter {
  void operator()(hd2_device *d) const { hd2_device_free(d); }
};
struct ServoDeleter {
  void operator()(hd2_servo *s) const { hd2_servo_free(s); }
};

// The shape of chai3d::cGenericHapticDevice's interface, on hd2.
class Hd2HapticDevice {
 public:
  explicit Hd2HapticDevice(std::string file = {}) : file_(std::move(file)) {}

  bool open() {
    hd2_device *d = nullptr;
    check(file_.empty() ? hd2_device_preset("hd2", &d) : hd2_device_from_file(file_.c_str(), &d),
          "device");
    std::unique_ptr<hd2_device, DeviceDeleter> device(d);
    motors_ = hd2_device_active_count(device.get());
    home_.assign(motors_, 0.0);
    encoders_.assign(motors_, 0.0);
    torques_.assign(motors_, 0.0);
    check(hd2_device_home_active(device.get(), home_.data()), "home");
    hd2_servo *s = nullptr;
    check(hd2_servo_new(device.get(), nullptr, &s), "servo");
    servo_.reset(s);
    return true;
  }

  bool close() {
    std::fill(torques_.begin(), torques_.end(), 0.0);
    writeMotorTorques();
    servo_.reset();
    return true;
  }

  // The handle position (m, world frame) from the encoders: the closed-chain FK.
  bool getPosition(std::array<double, 3> &p) {
    readEncoders();
    const double none[6] = {0, 0, 0, 0, 0, 0};
    if (hd2_servo_step(servo_.get(), encoders_.data(), none, pose_.data(), torques_.data()) != HD2_OK)
      return false;  // torques_ are zero: a failed cycle sends no force
    p = {pose_[3], pose_[7], pose_[11]};
    return true;
  }

  // The handle orientation of the last getPosition(), row-major.
  bool getRotation(std::array<double, 9> &r) const {
    for (int i = 0; i < 3; i++)
      for (int j = 0; j < 3; j++) r[3 * i + j] = pose_[4 * i + j];
    return true;
  }

  // Renders force f (N) and torque t (N·m) at the handle point, world axes.
  bool setForceAndTorque(const std::array<double, 3> &f, const std::array<double, 3> &t) {
    const double wrench[6] = {t[0], t[1], t[2], f[0], f[1], f[2]};
    bool ok = hd2_servo_render(servo_.get(), wrench, torques_.data(), nullptr) == HD2_OK;
    writeMotorTorques();  // zeros after a failure
    return ok;
  }

  bool setForce(const std::array<double, 3> &f) { return setForceAndTorque(f, {0.0, 0.0, 0.0}); }

  const std::vector<double> &torques() const { return torques_; }
  const std::array<double, 16> &pose() const { return pose_; }
  unsigned long cycle() const { return cycle_; }

 private:
  // Simulated encoders: a sweep of the motor angles about home.
  void readEncoders() {
    static const double sweep[6] = {1.0, 0.0, -1.0, 0.0, 0.5, 0.0};
    double d = 2e-3 * static_cast<double>(static_cast<long>(cycle_ % 20) - 10) / 10.0;
    for (size_t i = 0; i < motors_; i++) encoders_[i] = home_[i] + d * sweep[i % 6];
    cycle_++;
  }
  void writeMotorTorques() { /* a driver sends torques_ to the amplifiers here */ }

  std::string file_;
  size_t motors_ = 0;
  std::vector<double> home_, encoders_, torques_;
  std::array<double, 16> pose_{};
  std::unique_ptr<hd2_servo, ServoDeleter> servo_;
  unsigned long cycle_ = 0;
};

}  // namespace

int main(int argc, char **argv) try {
  Hd2HapticDevice device(argc > 1 ? argv[1] : "");
  int steps = argc > 2 ? std::stoi(argv[2]) : 20;
  device.open();
  std::array<double, 3> p{}, home{};
  for (int k = 0; k < steps; k++) {
    if (!device.getPosition(p)) check(HD2_ERROR_INVALID, "getPosition");
    if (k == 0) home = p;
    // A virtual spring to the first cycle's point, 200 N/m, and a small twist moment.
    std::array<double, 3> f{}, t{0.0, 0.01 * (k % 4 + 1), 0.0};
    for (int i = 0; i < 3; i++) f[i] = -200.0 * (p[i] - home[i]);
    if (!device.setForceAndTorque(f, t)) check(HD2_ERROR_INVALID, "setForceAndTorque");
    std::printf("step %d pose", k);
    for (double v : device.pose()) std::printf(" %.17g", v);
    std::printf(" tau");
    for (double v : device.torques()) std::printf(" %.17g", v);
    std::printf("\n");
  }
  device.close();
  return 0;
} catch (const std::exception &e) {
  std::fprintf(stderr, "chai3d_device: %s\n", e.what());
  return 1;
}
