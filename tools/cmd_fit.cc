// \brief `spinaxis fit fourier|poly|linear --csv FILE --t COL --y COL`: the report's refinement
//        fits (1.3.2-1.3.3) of one column of a CSV against its time column.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "estimator/csv.h"
#include "estimator/json.h"
#include "estimator/series_fit.h"
#include "models/errors.h"
#include "tools/commands.h"

namespace spinaxis::cli {
namespace {

struct FitOptions {
  std::string kind, csv, t_col, y_col, out;
  double omega_rad_s = 0.0;
  int max_degree = 20;
  double from_s = -std::numeric_limits<double>::infinity();
  double to_s = std::numeric_limits<double>::infinity();
  bool json = false;
};

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string PlusMinus(const std::string& name, double v, double se, const std::string& unit) {
  return "  " + name + " = " + Num(v) + " +- " + Num(se) + (unit.empty() ? "" : " " + unit) + "\n";
}

int RunFit(const FitOptions& o) {
  if (o.t_col == o.y_col) {
    throw InputError("fit: --t and --y name the same column '" + o.t_col + "'");
  }
  CsvTableSpec spec;
  CsvColumnSpec tc, yc;
  tc.name = o.t_col;
  tc.unit = "s";
  yc.name = o.y_col;
  spec.columns = {tc, yc};
  spec.time_column = o.t_col;
  spec.extra_columns_are_channels = true;
  const CsvTable table = ReadCsv(o.csv, spec);
  const std::vector<double>& t_all = table.Column(o.t_col);
  const std::vector<double>& y_all = table.Column(o.y_col);
  std::vector<double> t, y;
  for (size_t i = 0; i < t_all.size(); ++i) {
    if (t_all[i] >= o.from_s && t_all[i] <= o.to_s) {
      t.push_back(t_all[i]);
      y.push_back(y_all[i]);
    }
  }
  if (t.empty()) {
    throw InputError("fit: no rows of " + o.csv + " have " + o.t_col + " in [" + Num(o.from_s) +
                     ", " + Num(o.to_s) + "] s");
  }
  const std::string where = o.csv + " (" + o.y_col + " vs " + o.t_col + ", " +
                            std::to_string(t.size()) + " rows, " + Num(t.front()) + " to " +
                            Num(t.back()) + " s)";
  const LinearFit line = FitLinear(t, y);
  JsonValue j = JsonValue::MakeObject();
  j.Set("model", o.kind).Set("csv", o.csv).Set("t", o.t_col).Set("y", o.y_col);
  j.Set("n", t.size()).Set("t_begin_s", t.front()).Set("t_end_s", t.back());
  std::ostringstream text;
  std::vector<std::string> out_header{o.t_col, o.y_col};
  std::vector<std::vector<double>> out_columns{t, y};

  if (o.kind == "fourier") {
    const FourierFit f = FitFourier(t, y, o.omega_rad_s, true);
    const FourierFit fixed = FitFourier(t, y, f.omega_rad_s, false);
    const LinearDecision d = DecideLinear(line, fixed, t.size());
    j.Set("A", f.A).Set("B", f.B).Set("C", f.C).Set("D", f.D).Set("omega", f.omega_rad_s);
    j.Set("period_s", 2.0 * std::numbers::pi / f.omega_rad_s);
    j.Set("omega_start", f.omega_start_rad_s).Set("omega_from_spectrum", f.omega_from_spectrum);
    j.Set("rms", f.rms).Set("residual_sigma", f.residual_sigma).Set("rho", line.rho);
    JsonValue se = JsonValue::MakeObject();
    se.Set("A", f.se_A).Set("B", f.se_B).Set("C", f.se_C).Set("D", f.se_D)
        .Set("omega", f.se_omega_rad_s);
    j.Set("stderr", se);
    j.Set("prefer_linear", d.prefer_linear).Set("decision", d.reason);
    text << "Fourier fit Y = A + B t + C sin(w t) + D cos(w t) (Eq. 1.3-2) of " << where << "\n"
         << PlusMinus("A", f.A, f.se_A, "") << PlusMinus("B", f.B, f.se_B, "/s")
         << PlusMinus("C", f.C, f.se_C, "") << PlusMinus("D", f.D, f.se_D, "")
         << PlusMinus("omega", f.omega_rad_s, f.se_omega_rad_s, "rad/s")
         << "  period = " << Num(2.0 * std::numbers::pi / f.omega_rad_s) << " s (search started at "
         << Num(f.omega_start_rad_s) << " rad/s"
         << (f.omega_from_spectrum ? ", from the periodogram" : "") << ")\n"
         << "  RMS (Eq. 1.3-3) = " << Num(f.rms) << ", residual sigma = " << Num(f.residual_sigma)
         << "\n  rho = " << Num(line.rho) << "\n  " << d.reason << "\n";
    out_header.push_back("fit");
    out_columns.push_back(f.fitted);
  } else if (o.kind == "linear") {
    const FourierFit fixed = FitFourier(t, y, o.omega_rad_s, false);
    const LinearDecision d = DecideLinear(line, fixed, t.size());
    j.Set("A", line.A).Set("B", line.B).Set("rms", line.rms).Set("rho", line.rho);
    JsonValue se = JsonValue::MakeObject();
    se.Set("A", line.se_A).Set("B", line.se_B);
    j.Set("stderr", se);
    j.Set("omega_checked", fixed.omega_rad_s).Set("C_at_omega", fixed.C)
        .Set("D_at_omega", fixed.D);
    JsonValue se_cd = JsonValue::MakeObject();
    se_cd.Set("C", fixed.se_C).Set("D", fixed.se_D);
    j.Set("stderr_at_omega", se_cd);
    j.Set("prefer_linear", d.prefer_linear).Set("decision", d.reason);
    text << "Linear fit Y = A + B t of " << where << "\n"
         << PlusMinus("A", line.A, line.se_A, "") << PlusMinus("B", line.B, line.se_B, "/s")
         << "  RMS (Eq. 1.3-3) = " << Num(line.rms) << "\n  rho (1.3.3.2) = " << Num(line.rho)
         << "\n  Eq. 1.3-2 at fixed w = " << Num(fixed.omega_rad_s) << " rad/s"
         << (fixed.omega_from_spectrum ? " (periodogram)" : "") << ": C = " << Num(fixed.C)
         << " +- " << Num(fixed.se_C) << ", D = " << Num(fixed.D) << " +- " << Num(fixed.se_D)
         << "\n  " << d.reason << "\n";
    out_header.push_back("fit");
    out_columns.push_back(line.fitted);
  } else {  // poly
    const PolynomialFit p = FitPolynomial(t, y, o.max_degree);
    JsonValue rows = JsonValue::MakeArray();
    text << "Polynomial fits (Legendre basis on t mapped to [-1, 1] over " << Num(p.t_min_s)
         << ".." << Num(p.t_max_s) << " s) of " << where << "\n  degree  RMS (Eq. 1.3-3)  BIC\n";
    for (const PolynomialDegreeFit& d : p.degrees) {
      JsonValue r = JsonValue::MakeObject();
      r.Set("degree", d.degree).Set("rms", d.rms).Set("bic", d.bic);
      rows.Push(r);
      char line_buf[128];
      std::snprintf(line_buf, sizeof line_buf, "  %6d  %15.8g  %.8g\n", d.degree, d.rms, d.bic);
      text << line_buf;
    }
    j.Set("degrees", rows);
    j.Set("min_rms_degree", p.min_rms_degree).Set("bic_degree", p.bic_degree);
    j.Set("rms", p.degrees[p.min_rms_degree].rms).Set("rho", line.rho);
    for (const auto& [label, deg] :
         {std::pair<std::string, int>{"min_rms", p.min_rms_degree}, {"bic", p.bic_degree}}) {
      const PolynomialDegreeFit& d = p.degrees[deg];
      JsonValue c = JsonValue::MakeObject();
      c.Set("degree", deg).Set("basis", "legendre")
          .Set("coefficients", JsonValue::NumberArray(d.coefficients))
          .Set("stderr", JsonValue::NumberArray(d.stderr_coefficients));
      j.Set(label, c);
      text << "  " << (label == "bic" ? "BIC choice" : "minimum-RMS choice (the report's)")
           << ": degree " << deg << ", Legendre coefficients:\n";
      for (size_t k = 0; k < d.coefficients.size(); ++k) {
        text << "    P" << k << ": " << Num(d.coefficients[k]) << " +- "
             << Num(d.stderr_coefficients[k]) << "\n";
      }
      std::vector<double> fitted(t.size());
      for (size_t i = 0; i < t.size(); ++i) fitted[i] = p.Evaluate(deg, t[i]);
      out_header.push_back("fit_" + label);
      out_columns.push_back(std::move(fitted));
    }
    text << "  rho = " << Num(line.rho) << "\n";
  }
  if (!o.out.empty()) {
    WriteCsvAtomic(o.out, out_header, out_columns);
    j.Set("out", o.out);
    text << "  fitted series written to " << o.out << "\n";
  }
  std::cout << (o.json ? j.Dump(2) + "\n" : text.str());
  return 0;
}

}  // namespace

void AddFitCommand(CLI::App& app, Action* action) {
  auto o = std::make_shared<FitOptions>();
  CLI::App* cmd = app.add_subcommand(
      "fit", "refinement fits of the 1974 report (1.3.2-1.3.3): Fourier form A + B t + "
             "C sin(w t) + D cos(w t), polynomials up to degree 20, straight line with rho");
  cmd->add_option("kind", o->kind, "fourier | poly | linear")
      ->required()
      ->check(CLI::IsMember({"fourier", "poly", "linear"}));
  cmd->add_option("--csv", o->csv, "input CSV with a header")->required();
  cmd->add_option("--t", o->t_col, "time column [s] (strictly increasing)")->required();
  cmd->add_option("--y", o->y_col, "column to fit")->required();
  cmd->add_option("--omega", o->omega_rad_s,
                  "starting (fourier) or fixed (linear's check) w [rad/s]; 0: periodogram")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--max-degree", o->max_degree, "highest polynomial degree (poly), 0..20")
      ->check(CLI::Range(0, 20));
  cmd->add_option("--from", o->from_s, "first time to use [s]");
  cmd->add_option("--to", o->to_s, "last time to use [s]");
  cmd->add_flag("--json", o->json, "print one JSON object");
  cmd->add_option("--out", o->out, "write the fitted series as CSV");
  cmd->callback([action, o] {
    *action = [o] { return RunFit(*o); };
  });
}

}  // namespace spinaxis::cli
