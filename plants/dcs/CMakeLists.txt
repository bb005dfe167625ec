# plants/dcs/: the plant simulators as a DCS in front of fmpc-server (Historian.Ingest of every
# sample, Control.OptimizeMove for the NMPC). The arrows: plants → client, never server/storage.
fmpc_library(fmpc_plants_dcs
  SOURCES dcs_session.cc historian_stream.cc loop_pipe.cc remote_nmpc_controller.cc
  DEPS fmpc_plants fmpc_client fmpc_proto absl::status absl::statusor absl::strings
       absl::str_format)
