#include "html.hpp"

#include <cmath>
#include <cstdio>

namespace imucal::app::report {

std::string htmlEscape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string num(double v, int precision) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", precision, v);
  return buf;
}

void HtmlBuilder::heading(int level, const std::string& text, const std::string& id) {
  const std::string h = "h" + std::to_string(level);
  body_ += "<" + h + (id.empty() ? std::string() : " id=\"" + htmlEscape(id) + "\"") + ">" +
           htmlEscape(text) + "</" + h + ">\n";
}

void HtmlBuilder::paragraph(const std::string& text) { body_ += "<p>" + htmlEscape(text) + "</p>\n"; }

void HtmlBuilder::pre(const std::string& text) { body_ += "<pre>" + htmlEscape(text) + "</pre>\n"; }

void HtmlBuilder::table(const HtmlTable& t) {
  body_ += "<table>\n";
  if (!t.caption.empty()) body_ += "<caption>" + htmlEscape(t.caption) + "</caption>\n";
  body_ += "<tr>";
  for (const std::string& h : t.header) body_ += "<th>" + htmlEscape(h) + "</th>";
  body_ += "</tr>\n";
  for (const auto& row : t.rows) {
    body_ += "<tr>";
    for (const std::string& c : row) body_ += "<td>" + htmlEscape(c) + "</td>";
    body_ += "</tr>\n";
  }
  body_ += "</table>\n";
}

void HtmlBuilder::figure(const HtmlFigure& f) {
  body_ += "<figure id=\"" + htmlEscape(f.name) + "\">\n<a href=\"" + htmlEscape(f.name) +
           ".svg\"><img src=\"" + htmlEscape(f.name) + ".png\" width=\"" +
           std::to_string(f.width) + "\" height=\"" + std::to_string(f.height) + "\" alt=\"" +
           htmlEscape(f.title) + "\"></a>\n<figcaption><b>" + htmlEscape(f.title) + ".</b> " +
           htmlEscape(f.caption) + " <span class=\"files\">[";
  body_ += "<a href=\"" + htmlEscape(f.name) + ".svg\">SVG</a>";
  for (const std::string& d : f.data_files) {
    body_ += " · <a href=\"" + htmlEscape(d) + "\">" + htmlEscape(d) + "</a>";
  }
  body_ += " · <a href=\"" + htmlEscape(f.name) + ".gp\">gnuplot script</a>]</span></figcaption>\n</figure>\n";
}

void HtmlBuilder::links(const std::vector<std::pair<std::string, std::string>>& files) {
  body_ += "<ul class=\"files\">\n";
  for (const auto& [file, label] : files) {
    body_ += "<li><a href=\"" + htmlEscape(file) + "\">" + htmlEscape(file) + "</a>: " +
             htmlEscape(label) + "</li>\n";
  }
  body_ += "</ul>\n";
}

std::string htmlPage(const std::string& title, const std::string& body) {
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
         htmlEscape(title) +
         "</title>\n<style>\n"
         "body{font-family:sans-serif;max-width:1250px;margin:1em auto;padding:0 1em;color:#222}\n"
         "table{border-collapse:collapse;margin:0.8em 0}\n"
         "td,th{border:1px solid #bbb;padding:2px 8px;text-align:right;font-variant-numeric:tabular-nums}\n"
         "th{background:#eee}\ncaption{text-align:left;font-weight:bold;padding:4px 0}\n"
         "td:first-child,th:first-child{text-align:left}\n"
         "figure{margin:1.2em 0}\nimg{max-width:100%;height:auto;border:1px solid #ddd}\n"
         "figcaption{max-width:1200px}\n.files{color:#666;font-size:90%}\n"
         "pre{background:#f6f6f6;padding:6px;overflow-x:auto}\n"
         "</style>\n</head>\n<body>\n<h1>" +
         htmlEscape(title) + "</h1>\n" + body + "</body>\n</html>\n";
}

}  // namespace imucal::app::report
