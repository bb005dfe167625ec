// Methanol (1) – water (2) properties for the column model (PLANTS.md §3): Antoine vapour
// pressures (Smith–Van Ness–Abbott), Wilson activity coefficients, ideal liquid and vapour
// enthalpies with Watson-corrected heats of vaporization. Units: T in K, P in kPa, enthalpy in
// J/mol (reference: liquid at 298.15 K), molar volume in m³/mol.
#ifndef FMPC_PLANTS_INTERNAL_METHANOL_WATER_H_
#define FMPC_PLANTS_INTERNAL_METHANOL_WATER_H_

namespace fmpc::internal {

struct MethanolWater {
  // ln P/kPa = A − B/(t/°C + C)
  static constexpr double kAntoineA[2] = {16.5785, 16.3872};
  static constexpr double kAntoineB[2] = {3638.27, 3885.70};
  static constexpr double kAntoineC[2] = {239.500, 230.170};
  // Wilson: a12, a21 in cal/mol; liquid molar volumes in cm³/mol.
  static constexpr double kA12 = 107.38;
  static constexpr double kA21 = 469.55;
  static constexpr double kV1 = 40.73;
  static constexpr double kV2 = 18.07;
  static constexpr double kRCal = 1.987;  // cal/(mol K)
  // Liquid heat capacities near 298 K, J/(mol K).
  static constexpr double kCpLiquid[2] = {81.0, 75.5};
  // Heats of vaporization at the normal boiling points, J/mol, and the Watson data.
  static constexpr double kHvapAtTb[2] = {35.4e3, 40.7e3};
  static constexpr double kTb[2] = {337.84, 373.14};  // Antoine at 101.3 kPa
  static constexpr double kTc[2] = {512.5, 647.1};
  static constexpr double kTref = 298.15;

  // Saturation pressure of component i (0 = methanol, 1 = water), kPa.
  static double Psat(int i, double t_kelvin);
  // d ln Psat / dT, 1/K.
  static double DlnPsatDt(int i, double t_kelvin);
  // Wilson activity coefficients at liquid methanol fraction x (clamped to [0, 1]).
  static void Activity(double x, double t_kelvin, double* gamma1, double* gamma2);
  // Bubble-point temperature of liquid x at pressure p_kpa; *y_eq (may be null) gets the
  // equilibrium vapour methanol fraction. Newton on ln Σ x_i γ_i P_i^s − ln P.
  static double BubblePoint(double x, double p_kpa, double* y_eq);
  // Liquid molar volume, m³/mol (ideal mixing of the Wilson volumes).
  static double LiquidMolarVolume(double x) { return (x * kV1 + (1.0 - x) * kV2) * 1e-6; }
  static double LiquidEnthalpy(double x, double t_kelvin) {
    return (x * kCpLiquid[0] + (1.0 - x) * kCpLiquid[1]) * (t_kelvin - kTref);
  }
  static double HeatOfVaporization(int i, double t_kelvin);
  static double VapourEnthalpy(double y, double t_kelvin) {
    return LiquidEnthalpy(y, t_kelvin) + y * HeatOfVaporization(0, t_kelvin) +
           (1.0 - y) * HeatOfVaporization(1, t_kelvin);
  }
};

}  // namespace fmpc::internal

#endif  // FMPC_PLANTS_INTERNAL_METHANOL_WATER_H_
