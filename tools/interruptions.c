/* How often this machine interrupts a busy process, and for how long (issue 17, "tail
 * latency"): times 300000 chunks of the same arithmetic (~8 us each) and reports the
 * chunks that took more than 5 us longer than the median, their interval and size.
 *
 *     cc -O1 -o interruptions tools/interruptions.c && ./interruptions
 */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define N 300000

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e6 + t.tv_nsec / 1e3;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(void) {
    static double d[N], s[N], e[N];
    volatile double x = 0.0;
    for (int k = 0; k < N; k++) {
        double a = now_us();
        for (int i = 0; i < 4000; i++) x += i * 0.5;
        d[k] = now_us() - a;
    }
    for (int k = 0; k < N; k++) s[k] = d[k];
    qsort(s, N, sizeof(double), cmp);
    double med = s[N / 2], total = 0.0;
    int m = 0;
    for (int k = 0; k < N; k++) {
        total += d[k];
        if (d[k] > med + 5.0) e[m++] = d[k] - med;
    }
    if (m == 0) {
        printf("chunk %.2f us: no interruption above 5 us in %.2f s\n", med, total / 1e6);
        return 0;
    }
    qsort(e, m, sizeof(double), cmp);
    printf("%.2f s busy in chunks of %.2f us: %d interruptions above 5 us, one every %.0f us; "
           "their size median %.1f us, p90 %.1f us, max %.0f us\n",
           total / 1e6, med, m, total / m, e[m / 2], e[(int)(m * 0.9)], e[m - 1]);
    return 0;
}
