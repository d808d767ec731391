/* SpringMass: one mass of a chain, CoSimulation. M z'' = -k_w z - d_w z' + k_c (z_other - z)
 * + d_c (v_other - z'): a wall spring and damper, and the coupling spring and damper to the other
 * mass, whose position and velocity are inputs held over a step (RK4 sub-steps of a fiftieth of
 * the fastest period inside). */
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef struct {
    double z, v, z_other, v_other, M, k_w, d_w, k_c, d_c, z0, v0, a;
    int restored;
} Model;

#define N_STATES 2
#define N_REALS 12
#define N_INTEGERS 1
#define N_BOOLEANS 0
#define REALS(m)                                                                                    \
    ((double *[]){&(m)->z, &(m)->v, &(m)->z_other, &(m)->v_other, &(m)->M, &(m)->k_w, &(m)->d_w,   \
                  &(m)->k_c, &(m)->d_c, &(m)->z0, &(m)->v0, &(m)->a})
#define INTEGERS(m) ((int *[]){&(m)->restored})
#define BOOLEANS(m) ((int *[]){NULL})
#define STATES(m) ((double *[]){&(m)->z, &(m)->v})

static void MODEL_DEFAULTS(Model *m) {
    memset(m, 0, sizeof *m);
    m->M = 1.0;
    m->k_w = 10.0;
    m->d_w = 0.0;
    m->k_c = 1e4;
    m->d_c = 10.0;
}
static void MODEL_INITIALIZE(Model *m) {
    m->z = m->z0;
    m->v = m->v0;
}
static double accel(const Model *m, double z, double v) {
    return (-m->k_w * z - m->d_w * v + m->k_c * (m->z_other - z) + m->d_c * (m->v_other - v)) / m->M;
}
static void MODEL_OUTPUTS(Model *m) { m->a = accel(m, m->z, m->v); }
static void MODEL_DERIVATIVES(Model *m, double *d) {
    d[0] = m->v;
    d[1] = accel(m, m->z, m->v);
}
static const char *MODEL_STEP(Model *m, double t, double h) {
    (void)t;
    double period = 2 * 3.141592653589793 * sqrt(m->M / (m->k_w + m->k_c));
    int n = (int)ceil(h / (period / 50));
    if (n < 1) n = 1;
    double dt = h / n, z = m->z, v = m->v;
    for (int i = 0; i < n; i++) {
        double k1z = v, k1v = accel(m, z, v);
        double k2z = v + dt / 2 * k1v, k2v = accel(m, z + dt / 2 * k1z, v + dt / 2 * k1v);
        double k3z = v + dt / 2 * k2v, k3v = accel(m, z + dt / 2 * k2z, v + dt / 2 * k2v);
        double k4z = v + dt * k3v, k4v = accel(m, z + dt * k3z, v + dt * k3v);
        z += dt / 6 * (k1z + 2 * k2z + 2 * k3z + k4z);
        v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    m->z = z;
    m->v = v;
    return NULL;
}

#include "fmi2_common.c"
