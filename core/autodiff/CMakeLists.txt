fmpc_library(fmpc_autodiff INTERFACE DEPS Eigen3::Eigen)
