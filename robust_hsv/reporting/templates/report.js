// Sort the summary table by a click on a column header (again: the other way), by a cell's data-sort where it
// has one, else by its text; and widen a figure to the full width by a click on it. Nothing else: the page is
// complete without script.
(function () {
  "use strict";
  // a cell's sort key: a number where its text starts with one ('[0.39, 0.40]' by 0.39, 'inf' as Infinity),
  // else its text; null for none ('-' or empty), which sorts last either way
  function key(cell) {
    var s = cell.hasAttribute("data-sort") ? cell.getAttribute("data-sort") : cell.textContent.trim();
    if (s === "" || s === "-") { return null; }
    var m = /^[\[(]?\s*(-?inf|-?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?)/i.exec(s);
    if (!m) { return s; }
    return /inf/i.test(m[1]) ? (m[1].charAt(0) === "-" ? -Infinity : Infinity) : parseFloat(m[1]);
  }
  function compare(x, y) {
    if (typeof x === "number" && typeof y === "number") { return x - y; }
    if (typeof x === "number") { return -1; }
    if (typeof y === "number") { return 1; }
    return x.localeCompare(y);
  }
  Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), function (table) {
    var heads = table.tHead.rows[0].cells;
    Array.prototype.forEach.call(heads, function (th, col) {
      th.addEventListener("click", function () {
        var asc = th.getAttribute("aria-sort") !== "ascending";
        Array.prototype.forEach.call(heads, function (h) { h.removeAttribute("aria-sort"); });
        th.setAttribute("aria-sort", asc ? "ascending" : "descending");
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        rows.sort(function (a, b) {
          var x = key(a.cells[col]), y = key(b.cells[col]);
          if (x === null || y === null) { return (x === null) - (y === null); }
          return asc ? compare(x, y) : compare(y, x);
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });
  Array.prototype.forEach.call(document.querySelectorAll(".figs img"), function (img) {
    img.addEventListener("click", function () { img.parentNode.classList.toggle("wide"); });
  });
})();
