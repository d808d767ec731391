/* Probe: a test FMU (ModelExchange and CoSimulation) for what our models lack.
 * x' = u (exact over a CoSimulation step of constant u); x_alias shares x's value reference;
 * n_out = n_in and b_out = b_in show when a discrete input changed; a CoSimulation step longer
 * than h_max is discarded (fmi2Discard, not terminated); `restored` counts fmi2SetFMUstate calls. */
#include <math.h>
#include <stddef.h>
#include <string.h>

typedef struct {
    double x, der_x, u, h_max;
    int n_in, n_out, restored, steps;
    int b_in, b_out;
} Model;

#define N_STATES 1
#define N_REALS 4
#define N_INTEGERS 4
#define N_BOOLEANS 2
#define REALS(m) ((double *[]){&(m)->x, &(m)->der_x, &(m)->u, &(m)->h_max})
#define INTEGERS(m) ((int *[]){&(m)->n_in, &(m)->n_out, &(m)->restored, &(m)->steps})
#define BOOLEANS(m) ((int *[]){&(m)->b_in, &(m)->b_out})
#define STATES(m) ((double *[]){&(m)->x})

static void MODEL_DEFAULTS(Model *m) { memset(m, 0, sizeof *m); }
static void MODEL_INITIALIZE(Model *m) { (void)m; }
static void MODEL_OUTPUTS(Model *m) {
    m->der_x = m->u;
    m->n_out = m->n_in;
    m->b_out = m->b_in;
}
static void MODEL_DERIVATIVES(Model *m, double *d) { d[0] = m->u; }
static const char *MODEL_STEP(Model *m, double t, double h) {
    (void)t;
    if (m->h_max > 0 && h > m->h_max * (1 + 1e-9)) return "the step is longer than h_max";
    m->x += m->u * h;
    m->steps += 1;
    return NULL;
}

#include "fmi2_common.c"
