/* Times hd2_servo_step called from C through the shared library (scripts/bench-c runs it
 * beside crates/hd2-c/examples/step_timing.rs, the same loop on the Rust Servo).
 * The examples' sweep of readings about home and their wrench; ROUNDS rounds of N cycles,
 * printing the best round's ns per cycle. */
#define _POSIX_C_SOURCE 199309L
#include <hd2.h>

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

int main(int argc, char **argv) {
  int n = argc > 1 ? atoi(argv[1]) : 200000, rounds = argc > 2 ? atoi(argv[2]) : 5;
  hd2_device *dev = NULL;
  hd2_servo *servo = NULL;
  double home[6], angles[6], pose[16], tau[6];
  if (hd2_device_preset("hd2", &dev) != HD2_OK || hd2_device_home_active(dev, home) != HD2_OK ||
      hd2_servo_new(dev, NULL, &servo) != HD2_OK) {
    fprintf(stderr, "%s\n", hd2_last_error());
    return 1;
  }
  static const double sweep[6] = {1.0, 0.0, -1.0, 0.0, 0.5, 0.0};
  double best = 1e300;
  for (int r = 0; r < rounds; r++) {
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (int k = 0; k < n; k++) {
      double d = 2e-3 * (double)((k % 20) - 10) / 10.0, s = (double)(k % 4 + 1);
      for (int i = 0; i < 6; i++) angles[i] = home[i] + d * sweep[i];
      double wrench[6] = {0.0, 0.01 * s, 0.0, 0.5 * s, -1.0, 2.0};
      if (hd2_servo_step(servo, angles, wrench, pose, tau) != HD2_OK) {
        fprintf(stderr, "cycle %d: %s\n", k, hd2_last_error());
        return 1;
      }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / n;
    if (ns < best) best = ns;
  }
  printf("c %.1f ns per cycle (pose %.17g)\n", best, pose[3]);
  hd2_servo_free(servo);
  hd2_device_free(dev);
  return 0;
}
