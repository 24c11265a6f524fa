/* lfwbatch reports: sortable tables, and a count of the pictures that decoded. */
(function () {
  "use strict";
  function key(cell) {
    var raw = cell.getAttribute("data-sort");
    if (raw !== null) { return raw === "" ? null : Number(raw); }
    return cell.textContent.trim().toLowerCase();
  }
  function compare(a, b, dir) {
    if (a === null || b === null) { return a === b ? 0 : (a === null ? 1 : -1); }
    if (typeof a === "number" && typeof b === "number") { return dir * (a - b); }
    return dir * String(a).localeCompare(String(b), undefined, { numeric: true });
  }
  function sortBy(table, th, index) {
    var dir = th.getAttribute("aria-sort") === "ascending" ? -1 : 1;
    Array.prototype.forEach.call(table.querySelectorAll("th[aria-sort]"), function (h) {
      h.removeAttribute("aria-sort");
    });
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (r1, r2) { return compare(key(r1.cells[index]), key(r2.cells[index]), dir); });
    rows.forEach(function (r) { body.appendChild(r); });
    th.setAttribute("aria-sort", dir === 1 ? "ascending" : "descending");
  }
  Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), function (table) {
    if (!table.tHead || !table.tBodies.length) { return; }
    var heads = table.tHead.rows[table.tHead.rows.length - 1].cells;
    Array.prototype.forEach.call(heads, function (th, i) {
      th.tabIndex = 0;
      th.addEventListener("click", function () { sortBy(table, th, i); });
      th.addEventListener("keydown", function (ev) { if (ev.key === "Enter") { sortBy(table, th, i); } });
    });
  });
  window.addEventListener("load", function () {
    var imgs = document.querySelectorAll("img[data-plot]");
    var ok = 0;
    Array.prototype.forEach.call(imgs, function (img) { if (img.complete && img.naturalWidth > 0) { ok += 1; } });
    document.body.setAttribute("data-plots", String(imgs.length));
    document.body.setAttribute("data-plots-decoded", String(ok));
  });
}());
