/* floor_replay: the hand-written C floors of /work/shared/limit (plant_limit.c, controller_limit.c),
 * compiled from there unchanged, fed the inputs of a recorded coupled run, so that their cost per
 * step is counted with the same signals as the FMUs' (bench/fmu_replay.c).
 *
 *   cc -O2 -std=c11 -DPLANT      -I LIMIT_DIR -o floor_plant      floor_replay.c -lm
 *   cc -O2 -std=c11 -DCONTROLLER -I LIMIT_DIR -o floor_controller floor_replay.c -lm
 *   floor_plant|floor_controller CSV count|time [-n STEPS] [-r REPEAT]
 *
 * PLANT: plant_limit.c's right-hand side and its RK4 step (the body of its main loop, here the
 * function plant_step, which callgrind counts), fed actuator[i].force and road[i].z, road[i].vz of
 * row n: what the plant FMU with road.source = 1 is fed in bench/fmu_replay.c.
 * CONTROLLER: controller_limit.c's ctl_step (which callgrind counts) fed the ten measurements of
 * row n, for h = 1 ms exactly (as controller_cost.sh does). Not for the span the FMU's model
 * integrates (from its clock, the previous t + h, to t + h): from t = 8 s that span is a few ulp
 * longer than 1 ms on many steps, and ctl_step's substep count (floor(h / step * (1 - 1e-12)), the
 * count the FMU had before issue 13) then adds a second substep of ~1e-15 s, which no floor should.
 * count runs the steps once and prints a checksum; time prints the best of REPEAT runs in ns/step. */
#define REPLAY_PROGRAM "floor_replay"
#include "replay.h"

#ifdef PLANT
/* plant_limit.c's main is its benchmark loop with a pseudo-road; renamed out of the way. */
#define main plant_limit_main
#include "plant_limit.c"
#undef main

/* The body of plant_limit.c's main loop, the road given instead of drawn. */
__attribute__((noinline)) void plant_step(double x[14], const double Fu[4], const double zr[4], const double zrd[4]) {
    double k1[14], k2[14], k3[14], k4[14], t[14], h = 1e-3;
    rhs(x, Fu, zr, zrd, k1);
    for (int j = 0; j < 14; j++) t[j] = x[j] + h / 2 * k1[j];
    rhs(t, Fu, zr, zrd, k2);
    for (int j = 0; j < 14; j++) t[j] = x[j] + h / 2 * k2[j];
    rhs(t, Fu, zr, zrd, k3);
    for (int j = 0; j < 14; j++) t[j] = x[j] + h * k3[j];
    rhs(t, Fu, zr, zrd, k4);
    for (int j = 0; j < 14; j++) x[j] += h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
}
enum { NIN = 12 };
static const char *input_columns[NIN] = {"actuator[1].force", "actuator[2].force", "actuator[3].force",
                                         "actuator[4].force", "road[1].z", "road[2].z", "road[3].z", "road[4].z",
                                         "road[1].vz", "road[2].vz", "road[3].vz", "road[4].vz"};
static double run(const double *in, long steps) {
    double x[14] = {0}, acc = 0;
    for (long n = 0; n < steps; n++) {
        const double *u = in + n * NIN;
        plant_step(x, u, u + 4, u + 8);
        acc += x[0];
    }
    return acc;
}
#elif defined(CONTROLLER)
#define CTL_NO_MAIN
#include "controller_limit.c"

/* controller_limit.c's synthetic measurements are not used here: the recorded ones are. */
static void (*const unused_synth)(double, double *) __attribute__((unused)) = synth;

enum { NIN = 10 };
static const char *input_columns[NIN] = {"body.z", "body.vz", "body.pitch", "body.pitchRate", "body.roll",
                                         "body.rollRate", "suspension[1].deflection", "suspension[2].deflection",
                                         "suspension[3].deflection", "suspension[4].deflection"};
static double run(const double *in, long steps) {
    static Ctl ct;
    Out o;
    double acc = 0;
    ctl_init(&ct);
    for (long n = 0; n < steps; n++) {
        ctl_step(&ct, in + n * NIN, 1e-3, &o);
        for (int i = 0; i < 4; i++) acc += o.force[i];
    }
    return acc;
}
#else
#error "define PLANT or CONTROLLER"
#endif

int main(int argc, char **argv) {
    if (argc < 3) die("usage: %s CSV count|time [-n STEPS] [-r REPEAT]", argv[0]);
    long steps = -1;
    int repeat = 5, timing = !strcmp(argv[2], "time");
    if (!timing && strcmp(argv[2], "count")) die("MODE is count or time, not %s", argv[2]);
    for (int a = 3; a < argc; a++) {
        if (!strcmp(argv[a], "-n") && a + 1 < argc) steps = atol(argv[++a]);
        else if (!strcmp(argv[a], "-r") && a + 1 < argc) repeat = atoi(argv[++a]);
        else die("unknown argument %s", argv[a]);
    }
    read_csv(argv[1]);
    if (steps < 0 || steps > nrows - 1) steps = nrows - 1;
    double *in = malloc(sizeof(double) * (size_t)(steps + 1) * NIN);
    for (int k = 0; k < NIN; k++) {
        int j = column(input_columns[k]);
        if (j < 0) die("%s: no column %s", argv[1], input_columns[k]);
        for (long n = 0; n < steps; n++) in[n * NIN + k] = table[n * ncols + j];
    }
    double best = 1e300, acc = 0;
    for (int r = 0; r < (timing ? repeat : 1); r++) {
        double start = now_ns();
        acc = run(in, steps);
        double ns = (now_ns() - start) / (double)(steps ? steps : 1);
        if (ns < best) best = ns;
    }
    if (timing) printf("%.1f\n", best);
    else printf("checksum %.17g\n", acc);
    return 0;
}
