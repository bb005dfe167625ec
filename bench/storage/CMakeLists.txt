# Ingest throughput: the writer and raw batched INSERT into the same schema (docs/PERFORMANCE.md).
fmpc_benchmark(fmpc_storage_bench
  SOURCES storage_bench.cc
  DEPS fmpc_storage)
