# Figures 1 and 2 of the paper from paper_cartpole's aggregate.csv.
#   gnuplot -e "dir='runs/paper_cartpole'" experiments/plot_paper_cartpole.gp
# Columns: 1 strategy, 2 episode, 3 seeds, 4 return_mean, 5 return_ci95, 6 length_mean,
# 7 horizon_mean, 8 horizon_ci95, 9 model_error_mean, 10 model_error_ci95,
# 11 value_error_mean, 12 value_error_ci95. Bands are 95% CIs across seeds.
if (!exists("dir")) dir = "runs/paper_cartpole"
# Figures go to outdir (the mains pass a temporary folder and rename the PNGs into dir).
if (!exists("outdir")) outdir = dir
data = dir . "/aggregate.csv"
set datafile separator ","
set datafile missing "nan"
set terminal pngcairo size 900,600 enhanced font "sans,11"
set grid
set key top left
set xlabel "episode"
set style fill transparent solid 0.15 noborder

pick(s, c) = (strcol(1) eq s) ? column(c) : NaN
lo(s, c, w) = (strcol(1) eq s) ? column(c) - (valid(w) ? column(w) : 0) : NaN
hi(s, c, w) = (strcol(1) eq s) ? column(c) + (valid(w) ? column(w) : 0) : NaN
# Strategies present in the data, so that a missing one is skipped rather than failing.
has(s) = system("grep -c '^" . s . ",' " . data . " || true") + 0 > 0
# ... with at least one learning step (horizons and errors are NaN before learning starts).
hasv(s) = system("awk -F, '$1 == \"" . s . "\" && $7 != \"nan\"' " . data . " | wc -l") + 0 > 0

band_and_line(s, color) = sprintf("'%s' every ::1 using 2:(lo('%s',4,5)):(hi('%s',4,5)) with filledcurves lc rgb '%s' notitle, '%s' every ::1 using 2:(pick('%s',4)) with lines lw 2 lc rgb '%s' title '%s'", data, s, s, color, data, s, color, s)

# Figure 1 left: no rollout vs adaptive (normalized and not) vs fixed 1.
set output outdir . "/fig1_left.png"
set title "Average return: no rollout vs adaptive vs fixed 1 step"
set ylabel "return"
# CartPole returns lie in [0, limit]; with few seeds the t-based bands reach far beyond.
set yrange [0:*]
cmd = ""
do for [p in "none:#000000 adaptive:#d62728 adaptive-unnorm:#9467bd fixed1:#1f77b4"] {
  s = p[1:strstrt(p, ":") - 1]; col = p[strstrt(p, ":") + 1:]
  if (has(s)) { cmd = cmd . (strlen(cmd) ? ", " : "") . band_and_line(s, col) }
}
if (strlen(cmd)) { eval("plot " . cmd) }

# Figure 1 right: no rollout vs fixed H = 1, 3, 5, 10.
set output outdir . "/fig1_right.png"
set title "Average return: no rollout vs fixed H"
set yrange [0:*]
cmd = ""
do for [p in "none:#000000 fixed1:#1f77b4 fixed3:#2ca02c fixed5:#ff7f0e fixed10:#8c564b"] {
  s = p[1:strstrt(p, ":") - 1]; col = p[strstrt(p, ":") + 1:]
  if (has(s)) { cmd = cmd . (strlen(cmd) ? ", " : "") . band_and_line(s, col) }
}
if (strlen(cmd)) { eval("plot " . cmd) }

# Figure 2: horizon (top) and error estimates (bottom), normalized (left) and raw (right).
set output outdir . "/fig2.png"
set terminal pngcairo size 1200,800 enhanced font "sans,11"
set multiplot layout 2,2
do for [s in "adaptive adaptive-unnorm"] {
  if (hasv(s)) {
    set title "rollout steps: " . s
    set ylabel "mean horizon"
    unset logscale y
    set yrange [0:*]
    plot data every ::1 using 2:(lo(s,7,8)):(hi(s,7,8)) with filledcurves lc rgb "#000000" notitle, \
         data every ::1 using 2:(pick(s,7)) with lines lw 2 lc rgb "#000000" title "horizon"
  } else { set multiplot next }
}
do for [s in "adaptive adaptive-unnorm"] {
  if (hasv(s)) {
    set title "error estimates: " . s
    set ylabel "variance (" . (s eq "adaptive" ? "normalized" : "raw") . ")"
    set logscale y
    set yrange [*:*]
    plot data every ::1 using 2:(pick(s,9)) with lines lw 2 lc rgb "#d62728" title "dynamics model error", \
         data every ::1 using 2:(pick(s,11)) with lines lw 2 lc rgb "#2ca02c" title "state value error"
  } else { set multiplot next }
}
unset multiplot
