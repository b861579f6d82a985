// Entry point of the benchmark executable; the benchmarks live in the other files of native/bench.
#include <benchmark/benchmark.h>

BENCHMARK_MAIN();
