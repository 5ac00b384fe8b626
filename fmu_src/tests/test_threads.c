/* Two instances stepping in two threads give bit for bit what they give one after the other: no shared mutable
 * state in either FMI layer.  Each thread runs a different loop (other target, other gains) on each layer. */
#include <pthread.h>
#include <string.h>

#include "harness.h"
#include "sim.h"

typedef struct {
    SimKind kind;
    double q_ref[3], kp, kd;
    Trajectory result;
} Job;

static void *run(void *arg) {
    Job *j = (Job *)arg;
    for (int rep = 0; rep < 5; rep++) simulate(j->kind, j->q_ref, j->kp, j->kd, true, &j->result);
    return NULL;
}

static Job jobs[4], alone[4];

int main(void) {
    (void)wallmo_token(); /* computed once before the threads start */
    (void)wallmo_token3();
    const Job init[4] = {{SIM_FMI2_CS, {0.7, 0.95, 0.9}, 4000.0, 600.0, {{{0}}, {{0}}, false}},
                         {SIM_FMI2_CS, {0.2, 0.8, 0.3}, 2500.0, 300.0, {{{0}}, {{0}}, false}},
                         {SIM_FMI3_CS, {0.7, 0.95, 0.9}, 4000.0, 600.0, {{{0}}, {{0}}, false}},
                         {SIM_FMI3_ME, {0.2, 0.8, 0.3}, 2500.0, 300.0, {{{0}}, {{0}}, false}}};
    for (int i = 0; i < 4; i++) {
        alone[i] = init[i];
        run(&alone[i]);
        jobs[i] = init[i];
    }
    for (int pair = 0; pair < 2; pair++) {
        pthread_t t[2];
        for (int k = 0; k < 2; k++) CHECK(pthread_create(&t[k], NULL, run, &jobs[2 * pair + k]) == 0);
        for (int k = 0; k < 2; k++) CHECK(pthread_join(t[k], NULL) == 0);
    }
    /* And all four at once. */
    Job more[4];
    memcpy(more, init, sizeof more);
    pthread_t t[4];
    for (int k = 0; k < 4; k++) CHECK(pthread_create(&t[k], NULL, run, &more[k]) == 0);
    for (int k = 0; k < 4; k++) CHECK(pthread_join(t[k], NULL) == 0);
    for (int i = 0; i < 4; i++) {
        CHECK(alone[i].result.ok && jobs[i].result.ok && more[i].result.ok);
        CHECK(memcmp(&alone[i].result, &jobs[i].result, sizeof alone[i].result) == 0);
        CHECK(memcmp(&alone[i].result, &more[i].result, sizeof alone[i].result) == 0);
    }
    return test_report("test_threads");
}
