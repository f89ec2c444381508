/* The cross-core round trip of this machine, window by window: two threads,
 * one pinned to CPU 0 and one to CPU 1, ping-pong on an atomic for 60
 * windows of 0.25 s, and each window's mean round trip is printed (ns).
 * On a VM whose CPUs the host moves between its cores, the figure jumps
 * between spells (here 0.13 and 0.35 us, spells of 5 to 10 s): what moves
 * a lockstep network's pace from one run to the next (README, Throughput).
 *
 *   cc -O2 -pthread scripts/cross_core_spells.c -o /tmp/spells && /tmp/spells
 */
#define _GNU_SOURCE
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <time.h>

static _Atomic long flag = 0;
static _Atomic int stop = 0;

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static void pin(int cpu) {
    cpu_set_t s;
    CPU_ZERO(&s);
    CPU_SET(cpu, &s);
    pthread_setaffinity_np(pthread_self(), sizeof s, &s);
}

/* answers every odd value with the next even one */
static void *far_end(void *arg) {
    (void)arg;
    pin(1);
    long v = 1;
    while (!atomic_load(&stop)) {
        while (atomic_load(&flag) != v && !atomic_load(&stop)) {
        }
        atomic_store(&flag, v + 1);
        v += 2;
    }
    return NULL;
}

int main(void) {
    pthread_t t;
    if (pthread_create(&t, NULL, far_end, NULL) != 0) {
        perror("pthread_create");
        return 1;
    }
    pin(0);
    long v = 0;
    for (int w = 0; w < 60; w++) {
        double t0 = now();
        long n = 0;
        while (now() - t0 < 0.25) {
            atomic_store(&flag, v + 1);
            while (atomic_load(&flag) != v + 2) {
            }
            v += 2;
            n++;
        }
        printf("%.0f ", (now() - t0) / n * 1e9);
        fflush(stdout);
    }
    atomic_store(&stop, 1);
    pthread_join(t, NULL);
    printf(" ns a round trip, window by window\n");
    return 0;
}
