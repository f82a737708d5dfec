// libFuzzer target: truth.csv / prediction CSVs (seamtrack score reads any file
// it is given).
//
// parse_table() either returns a table or throws DatasetError (one line,
// naming the file); anything else escaping is a finding. A table has a y
// column list of names starting with 'y' and one value per column in every
// entry, lines 0 (calibration) or 1 (groove).
//
// Round trip (dataset.hpp: "decimals < 0 writes the shortest text that parses
// back to the same double, so a score computed in memory equals one computed
// from the file. NaN = empty cell"): format_table() parses back to the same
// columns, keys and bit-identical numbers (any NaN = any NaN). format_table()
// writes column names unquoted, as the writers only ever use y<r> names, so
// the round trip is checked only for tables whose names need no CSV quoting
// (no ',', CR, LF or NUL). With fixed decimals (truth files: 3) values come
// back within half a unit of the last decimal.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>

#include "dataset/dataset.hpp"
#include "tests/fuzz/fuzz_support.hpp"

namespace {

using seamtrack::eval::DatasetError;
using seamtrack::eval::SeamTable;

bool same_bits(double a, double b) {
    if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
    return std::memcmp(&a, &b, sizeof a) == 0;
}

bool close_fixed(double a, double b, int decimals) {
    if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
    if (std::isinf(a) || std::isinf(b)) return a == b;
    const double half_unit = 0.5 * std::pow(10.0, -decimals);
    return std::fabs(a - b) <= half_unit * (1 + 1e-9) + std::fabs(a) * 4 * std::numeric_limits<double>::epsilon();
}

bool plain_name(const std::string& s) { return s.find_first_of(std::string(",\r\n\0", 4)) == std::string::npos; }

SeamTable reparse(const std::string& text, const std::string& input) {
    try {
        return seamtrack::eval::parse_table(text, "truth.csv");
    } catch (const DatasetError& e) {
        fuzz_finding("format_table() output does not parse again", e.what(), input);
    }
}

template <class Same>
void compare(const SeamTable& a, const SeamTable& b, const std::string& input, Same same) {
    FUZZ_CHECK(a.columns == b.columns, "round trip changed the columns", input);
    FUZZ_CHECK(a.has_confidence == b.has_confidence, "round trip changed has_confidence", input);
    FUZZ_CHECK(a.entries.size() == b.entries.size(), "round trip changed the number of entries", input);
    auto ib = b.entries.begin();
    for (auto ia = a.entries.begin(); ia != a.entries.end(); ++ia, ++ib) {
        FUZZ_CHECK(ia->first == ib->first, "round trip changed a (frame, line) key", input);
        // Without a confidence column every entry reads 0 (score.py's rule) both times.
        FUZZ_CHECK(same_bits(ia->second.confidence, ib->second.confidence), "round trip changed a confidence", input);
        FUZZ_CHECK(ia->second.x.size() == ib->second.x.size(), "round trip changed a row's size", input);
        for (std::size_t k = 0; k < ia->second.x.size(); ++k)
            FUZZ_CHECK(same(ia->second.x[k], ib->second.x[k]), "round trip changed a value", input);
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace seamtrack::eval;
    const std::string text(reinterpret_cast<const char*>(data), size);
    const auto table = fuzz_read_dataset<DatasetError>(parse_table, text, "truth.csv");
    if (!table) return 0;
    const SeamTable& t = *table;
    bool plain = true;
    for (const auto& c : t.columns) {
        FUZZ_CHECK(!c.empty() && c[0] == 'y', "a position column not starting with 'y'", c);
        plain = plain && plain_name(c);
    }
    for (const auto& [key, e] : t.entries) {
        FUZZ_CHECK(key.second == 0 || key.second == 1, "line index", text);
        FUZZ_CHECK(e.x.size() == t.columns.size(), "entry size != number of y columns", text);
        if (!t.has_confidence) FUZZ_CHECK(e.confidence == 0.0, "confidence without a confidence column", text);
    }
    if (!plain) return 0;

    const SeamTable exact = reparse(format_table(t), text);
    compare(t, exact, text, same_bits);
    const SeamTable fixed = reparse(format_table(t, 3), text);
    compare(t, fixed, text, [](double a, double b) { return close_fixed(a, b, 3); });
    return 0;
}
