# The kernel defaults chosen from the device check's rows (workgroups.txt: "LABEL: <bench row>"),
# by the rule stated in docs/gpu.md §Workgroup size before any real GPU was measured:
#
# - every setting is compared with the default row, "workgroup 64", by the kernel's own rate
#   where both rows have one (timestamps), else by the wall-clock rate;
# - its noise is the largest of 5 %, the two rows' spreads ((max − min) / median of the timed
#   generations) and the difference between "workgroup 64" and its repeat "workgroup 64 again";
# - a setting replaces the default only when its rate exceeds the default's by more than that
#   noise; among workgroup sizes that do, the fastest.
#
# Prints each row against the default, then one "choose" line per setting; with -v vendor=ID
# -v card=NAME (the adapter's PCI vendor id and name, from bench-gpu.json) a chosen size comes
# with its table entry. Called by scripts/device-check.sh; tested by
# tests/integration/gpu/device_check.rs.
BEGIN { FS = ": " }
function abs(x) { return x < 0 ? -x : x }
function max(a, b) { return a > b ? a : b }

NF >= 2 {
  split($2, f, " +")
  n++
  label[n] = $1; wall[n] = f[6]; spread[n] = f[8] / 100; kern[n] = f[length(f)] + 0
  if ($1 == "workgroup 64" && !base) base = n
  if ($1 == "workgroup 64 again") again = n
}

# Rate of row i over the default's, by the measure both rows have.
function ratio(i) {
  return (kern[i] > 0 && kern[base] > 0) ? kern[i] / kern[base] : wall[i] / wall[base]
}
function measure(i) { return (kern[i] > 0 && kern[base] > 0) ? "kernel" : "wall" }
function noise(i) {
  return max(max(0.05, repeat_noise), max(spread[i], spread[base]))
}
function beats(i) { return ratio(i) > 1 + noise(i) }
# The row labelled `name`, or 0.
function row(name,   i) { for (i = 1; i <= n; i++) if (label[i] == name) return i; return 0 }
# "kept: <default>" or the setting's own name, for a setting with one alternative row.
function choose_one(what, default_name, row_label, alt_name, extra,   i) {
  i = row(row_label)
  if (!i) { printf "choose %s: %s (kept: no \"%s\" row)\n", what, default_name, row_label; return }
  if (beats(i))
    printf "choose %s: %s (%s %.3f x the default, noise %.1f %%)%s\n", what, alt_name,
      measure(i), ratio(i), 100 * noise(i), extra
  else if (ratio(i) < 1)
    printf "choose %s: %s (kept: %s is slower, %.3f x)\n", what, default_name, alt_name, ratio(i)
  else
    printf "choose %s: %s (kept: %s %.3f x, within the noise %.1f %%)\n", what, default_name,
      alt_name, ratio(i), 100 * noise(i)
}

END {
  if (!base || wall[base] <= 0) {
    print "choose: nothing (no \"workgroup 64\" row to compare with)"
    exit
  }
  repeat_noise = again ? abs(ratio(again) - 1) : 0
  for (i = 1; i <= n; i++)
    printf "vs workgroup 64: %-24s wall %.3f, kernel %s, spread %.1f %%\n", label[i],
      wall[i] / wall[base], (kern[i] > 0 && kern[base] > 0) ? sprintf("%.3f", kern[i] / kern[base]) : "-",
      100 * spread[i]
  if (again)
    printf "noise: workgroup 64 measured twice differs by %.1f %% (%s)\n", 100 * repeat_noise,
      measure(again)
  else
    print "noise: no \"workgroup 64 again\" row; the spreads and 5 % alone"

  best = 0
  for (i = 1; i <= n; i++)
    if (label[i] ~ /^workgroup [0-9]+$/ && i != base && beats(i) && (!best || ratio(i) > ratio(best)))
      best = i
  if (best) {
    size = label[best]; sub(/^workgroup /, "", size)
    printf "choose workgroup size: %s (%s %.3f x workgroup 64, noise %.1f %%): an entry of " \
      "src/eval/gpu/vendor.rs MEASURED_WORKGROUPS for this vendor\n", size, measure(best),
      ratio(best), 100 * noise(best)
    if (vendor != "")
      printf "  MeasuredWorkgroup { vendor: %#x, workgroup_size: %s, card: \"%s\", " \
        "measured_in: \"docs/results/device/<this folder>\" },\n", vendor, size, card
  } else
    print "choose workgroup size: 64 (kept: no size beat it by more than the noise)"
  choose_one("params memory", "uniform", "params storage", "storage",
    ": ParamsMemory::choose for a single scenario")
  if (row("window full") && beats(row("window full")) && \
      (!row("window running") || !beats(row("window running")) || \
       ratio(row("window full")) >= ratio(row("window running"))))
    choose_one("window sum", "blocks", "window full", "full", ": ChatterSum's default")
  else
    choose_one("window sum", "blocks", "window running", "running",
      ": ChatterSum's default; it changes results at rounding level, so the committed results are regenerated with it")
  choose_one("rk4 sums", "end", "rk4 sums early", "early", ": Rk4Sums's default")
  choose_one("leg loads", "at-use", "leg held", "held", ": LegLoads's default")
  i = row("steps per dispatch 500")
  if (i)
    printf "split in time: 500-step dispatches run at %.3f x one dispatch per run (%s)\n",
      ratio(i), measure(i)
}
