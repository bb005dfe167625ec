#include <algorithm>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "client/cli/commands.h"
#include "client/cli/printers.h"
#include "client/csv_samples.h"
#include "client/progress_bar.h"
#include "client/table.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"
#include "fmpc/v1/historian.grpc.pb.h"

namespace fmpc::cli {

namespace v1 = fmpc::v1;

HistorianCommands::HistorianCommands(CLI::App* app, Cli* cli) : cli_(cli) {
  AddIngest(app);
  AddQuery(app);
  CLI::App* tags = app->add_subcommand("tags", "tags known to the historian");
  tags->add_option("PREFIX", prefix_);
  tags->callback(cli_->Run([this] {
    v1::ListTagsRequest request;
    request.set_prefix(prefix_);
    return cli_->Unary(cli_->c().historian(), &v1::Historian::Stub::ListTags, request,
                       [](const v1::ListTagsResponse& r) {
                         Table t({"TAG", "UNIT", "FIRST", "LAST"});
                         for (const auto& x : r.tags()) {
                           t.AddRow({x.name(), x.unit(), Time(x.first_timestamp_us()),
                                     Time(x.last_timestamp_us())});
                         }
                         t.Print(std::cout);
                       });
  }));
}

void HistorianCommands::AddIngest(CLI::App* app) {
  CLI::App* ingest = app->add_subcommand("ingest", "import historian samples from CSV");
  ingest
      ->add_option("--csv", csv_path_,
                   "long (tag,timestamp,value[,quality]) or wide (timestamp,TAG,...) CSV file")
      ->required();
  ingest->add_option("--time-unit", time_unit_,
                     "unit of numeric timestamps: auto (by magnitude), s, ms, us, ns");
  ingest->add_option("--tz", time_zone_,
                     "time zone of date-times without an offset: UTC, +01:00, Europe/Berlin");
  ingest->add_option("--quality-codes", quality_codes_,
                     "numeric qualities: auto (0/1/2, OPC DA 3-255, OPC UA >= 2^30), opc-da, "
                     "opc-ua");
  ingest->add_option("--batch", import_options_.batch_samples, "samples per batch")
      ->check(CLI::Range(1, 100000));
  ingest->add_flag("--keep-first", import_options_.keep_first, "keep stored samples on duplicates");
  ingest->callback(cli_->Run([this] { return Ingest(); }));
}

absl::Status HistorianCommands::Ingest() {
  CsvReadOptions& read = import_options_.read;
  FMPC_ASSIGN_OR_RETURN(read.time_unit, ParseCsvTimeUnit(time_unit_, "--time-unit"));
  if (!time_zone_.empty()) {
    FMPC_ASSIGN_OR_RETURN(read.time_zone, ParseCsvTimeZone(time_zone_, "--tz"));
  }
  FMPC_ASSIGN_OR_RETURN(read.quality_codes,
                        ParseCsvQualityCodes(quality_codes_, "--quality-codes"));
  ProgressBar bar(!cli_->json());
  import_options_.progress = [&bar](double f, int64_t sent) {
    bar.Update(f, absl::StrCat(sent, " samples sent"));
  };
  absl::StatusOr<v1::IngestResponse> r = ImportCsv(cli_->c(), csv_path_, import_options_);
  bar.Done();
  if (!r.ok()) return r.status();
  return cli_->Answer(grpc::Status::OK, *r, [](const v1::IngestResponse& a) {
    Table t({"SAMPLES", "ACCEPTED", "REPLACED", "KEPT_FIRST", "REJECTED"});
    t.AddRow({absl::StrCat(a.samples()), absl::StrCat(a.accepted()), absl::StrCat(a.replaced()),
              absl::StrCat(a.kept_first_skipped()), absl::StrCat(a.rejected())});
    t.Print(std::cout);
    for (const auto& e : a.errors()) {
      std::cout << "batch " << e.batch_index() << " sample " << e.sample_index() << ": "
                << e.message() << "\n";
    }
  });
}

void HistorianCommands::AddQuery(CLI::App* app) {
  CLI::App* query = app->add_subcommand("query", "stored samples of tags");
  query->add_option("TAG", tags_)->required();
  query->add_option("--from", from_text_,
                    "range start: µs, RFC 3339, now, or an age (-15m, -1h, -2d)");
  query->add_option("--to", to_text_, "range end (as --from)");
  CLI::Option* limit_flag = query->add_option("--limit", limit_, "the oldest N points per tag");
  query->add_option("--last", last_, "the newest N points per tag (printed oldest first)")
      ->check(CLI::Range(1, 1000000))
      ->excludes(limit_flag);
  query->callback(cli_->Run([this] { return Query(); }));
}

absl::Status HistorianCommands::Query() const {
  v1::QueryRequest request;
  for (const auto& t : tags_) request.add_tags(t);
  const int64_t now = absl::ToUnixMicros(absl::Now());
  if (!from_text_.empty()) {
    FMPC_ASSIGN_OR_RETURN(const int64_t t, ParseTimeArgUs(from_text_, "--from", now));
    request.set_from_us(t);
  }
  if (!to_text_.empty()) {
    FMPC_ASSIGN_OR_RETURN(const int64_t t, ParseTimeArgUs(to_text_, "--to", now));
    request.set_to_us(t);
  }
  request.set_limit(last_ > 0 ? last_ : limit_);
  if (last_ > 0) request.set_order(v1::QUERY_ORDER_DESCENDING);
  v1::QueryResponse response;
  auto context = cli_->c().NewContext();
  const grpc::Status status = cli_->c().historian().Query(context.get(), request, &response);
  if (last_ > 0) {  // newest first from the server; people read oldest first
    for (auto& s : *response.mutable_series()) {
      std::reverse(s.mutable_points()->begin(), s.mutable_points()->end());
    }
  }
  return cli_->Answer(status, response, [](const v1::QueryResponse& r) {
    if (r.series_size() > 1) {
      PrintAligned(r);
      return;
    }
    Table t({"TAG", "TIME", "VALUE", "QUALITY"});
    for (const auto& s : r.series()) {
      for (const auto& p : s.points()) {
        t.AddRow({s.tag(), FormatTimestampUs(p.timestamp_us()), Num(p.value()),
                  v1::Quality_Name(p.quality()).substr(8)});
      }
    }
    t.Print(std::cout);
  });
}

}  // namespace fmpc::cli
