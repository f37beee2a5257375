#pragma once
// The report's HTML page: one self-contained file (inline style, no scripts, no external
// resources) with the tables and the figures as <img> of the PNGs, every link relative.
#include <string>
#include <vector>

namespace imucal::app::report {

[[nodiscard]] std::string htmlEscape(const std::string& s);

struct HtmlTable {
  std::string caption;
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;  ///< plain text cells (escaped when written)
};

/// A figure as the page shows it: NAME.png linked to NAME.svg, and links to its data and script.
struct HtmlFigure {
  std::string name;
  std::string title;
  std::string caption;
  int width = 0;
  int height = 0;
  std::vector<std::string> data_files;  ///< CSV files beside it
};

/// Appends blocks to a page body.
class HtmlBuilder {
 public:
  void heading(int level, const std::string& text, const std::string& id = {});
  void paragraph(const std::string& text);
  void pre(const std::string& text);
  void table(const HtmlTable& t);
  void figure(const HtmlFigure& f);
  /// A list of links to files beside the page: (file, label).
  void links(const std::vector<std::pair<std::string, std::string>>& files);
  void raw(const std::string& html) { body_ += html; }
  [[nodiscard]] const std::string& body() const { return body_; }

 private:
  std::string body_;
};

/// The whole page.
[[nodiscard]] std::string htmlPage(const std::string& title, const std::string& body);

/// Number formatting for tables: %.6g, or "-" for a non-finite value.
[[nodiscard]] std::string num(double v, int precision = 6);

}  // namespace imucal::app::report
