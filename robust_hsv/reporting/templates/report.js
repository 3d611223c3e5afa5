// Sort the summary table by a click on a column header: by a cell's data-sort where it has one, else by its
// text, numbers as numbers ('inf' too; a range 'a..b' or 'a/b' by its first number), '-' (none) last; and
// widen a figure to the full width by a click on it. Nothing else: the page is complete without script.
(function () {
  "use strict";
  function key(cell) {
    var s = cell.hasAttribute("data-sort") ? cell.getAttribute("data-sort") : cell.textContent.trim();
    if (s === "-") { return ""; }
    return s.replace(/^inf/, "Infinity").replace(/^-inf/, "-Infinity");
  }
  function compare(x, y) {
    var nx = parseFloat(x), ny = parseFloat(y);
    if (!isNaN(nx) && !isNaN(ny)) { return nx - ny; }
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
          if (x === "" || y === "") { return (x === "") - (y === ""); }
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
