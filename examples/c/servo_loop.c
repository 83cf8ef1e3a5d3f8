/* A 1 kHz-style servo loop on hd2's C API: the HD² preset (or a device file given as the first
 * argument), motor angles swept about home, a wrench to render each cycle.
 *
 *   cc servo_loop.c $(pkg-config --cflags --libs hd2) -o servo_loop && ./servo_loop [device.toml] [steps]
 *
 * Prints one line per cycle, "step K pose <16 values, row-major> tau <one per motor>", at full
 * precision (the tests compare it with Python's hd2.Servo), then the conditioning, the device
 * Jacobian's size and what a bad reading does. Exits 1 on an unexpected failure. */
#include <hd2.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

static int fail(const char *what, hd2_status s) {
  fprintf(stderr, "%s: %s: %s\n", what, hd2_status_name(s), hd2_last_error());
  return 1;
}

int main(int argc, char **argv) {
  hd2_device *device = NULL;
  hd2_status s = argc > 1 ? hd2_device_from_file(argv[1], &device)
                          : hd2_device_preset("hd2", &device);
  if (s != HD2_OK) return fail("device", s);
  int steps = argc > 2 ? atoi(argv[2]) : 20;

  size_t n = hd2_device_active_count(device);
  char name[64];
  hd2_device_name(device, name, sizeof name);
  printf("device %s, %zu motors:", name, n);
  for (size_t i = 0; i < n; i++) {
    hd2_device_active_name(device, i, name, sizeof name);
    printf(" %s", name);
  }
  printf("\n");

  double *home = calloc(n, sizeof *home), *angles = calloc(n, sizeof *angles);
  double *tau = calloc(n, sizeof *tau), *jacobian = calloc(6 * n, sizeof *jacobian);
  if (!home || !angles || !tau || !jacobian) return 1;
  if ((s = hd2_device_home_active(device, home)) != HD2_OK) return fail("home", s);

  hd2_servo *servo = NULL;
  if ((s = hd2_servo_new(device, NULL, &servo)) != HD2_OK) return fail("servo", s);
  hd2_device_free(device); /* the servo holds its own copy */

  static const double sweep[6] = {1.0, 0.0, -1.0, 0.0, 0.5, 0.0};
  double pose[16];
  for (int k = 0; k < steps; k++) {
    double d = 2e-3 * (double)((k % 20) - 10) / 10.0;
    for (size_t i = 0; i < n; i++) angles[i] = home[i] + d * sweep[i % 6];
    double scale = (double)(k % 4 + 1);
    double wrench[6] = {0.0, 0.01 * scale, 0.0, 0.5 * scale, -1.0, 2.0}; /* [m; f] */
    if ((s = hd2_servo_step(servo, angles, wrench, pose, tau)) != HD2_OK)
      return fail("step", s);
    printf("step %d pose", k);
    for (int i = 0; i < 16; i++) printf(" %.17g", pose[i]);
    printf(" tau");
    for (size_t i = 0; i < n; i++) printf(" %.17g", tau[i]);
    printf("\n");
  }

  hd2_step_info info;
  hd2_conditioning c;
  size_t cols = 0;
  if ((s = hd2_servo_last_step(servo, &info)) != HD2_OK) return fail("last step", s);
  if ((s = hd2_servo_conditioning(servo, &c)) != HD2_OK) return fail("conditioning", s);
  if ((s = hd2_servo_device_jacobian(servo, jacobian, 6 * n, &cols)) != HD2_OK)
    return fail("jacobian", s);
  printf("info iterations %u residual %.3g condition %.17g class %d jacobian 6x%zu\n",
         info.iterations, info.closure_residual, c.condition, (int)c.classification, cols);

  /* A NaN reading: the step fails, the torques are zeroed, the servo keeps its state. */
  angles[0] = NAN;
  double wrench[6] = {0, 0, 0, 0, 0, 1};
  s = hd2_servo_step(servo, angles, wrench, pose, tau);
  int zeroed = 1;
  for (size_t i = 0; i < n; i++) zeroed &= tau[i] == 0.0;
  printf("bad reading: %s (torques %s): %s\n", hd2_status_name(s), zeroed ? "zero" : "NOT ZERO",
         hd2_last_error());

  hd2_servo_free(servo);
  free(home), free(angles), free(tau), free(jacobian);
  return s == HD2_ERROR_INVALID && zeroed ? 0 : 1;
}
