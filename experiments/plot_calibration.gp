# Figures of a calibrate_rollout folder (docs/calibration.md):
#   gnuplot -e "dir='runs/calibrate_vlearning_CartPole-v1'" experiments/plot_calibration.gp
# calibration_by_step.png: true error e_h, f's variance u_h and V's variance w_h by model step (means
#   over start states, then over seeds);
# calibration_spearman.png: Spearman's rho between u_h and e_h by step (mean over seeds);
# calibration_reliability.png: the reliability bins of f (per dimension) and of V, predicted
#   against observed squared error, log-log, with the diagonal of a calibrated variance;
# calibration_horizons.png: how many start states the adaptive test and the oracle give each horizon.
if (!exists("dir")) dir = "runs/calibrate"
if (!exists("outdir")) outdir = dir
steps = dir . "/calibration_steps.csv"
bins = dir . "/calibration_bins.csv"
horizons = dir . "/calibration_horizons.csv"
set datafile separator ","
set datafile missing "nan"
set terminal pngcairo size 1000,640 enhanced font "sans,11"
set grid
episodes = system("tail -n +2 " . steps . " | cut -d, -f2 | sort -n | uniq | tr '\\n' ' '")
# Means over seeds per (episode, step): episode, step, e, u, w, rho (seeds with a defined rho).
means = "< awk -F, 'NR > 1 { k = $2 \",\" $3; n[k]++; e[k] += $5; u[k] += $7; w[k] += $9; if ($10 != \"nan\") { r[k] += $10; m[k]++ } } END { for (k in n) print k \",\" e[k] / n[k] \",\" u[k] / n[k] \",\" w[k] / n[k] \",\" (m[k] ? r[k] / m[k] : \"nan\") }' " . steps . " | sort -t, -k1,1n -k2,2n"
at(e, c) = (column(1) == e) ? column(c) : NaN

set output outdir . "/calibration_by_step.png"
set title "True error of the particle mean (e), f's variance (u) and V's variance (w), normalized"
set xlabel "model step h"
set ylabel "mean over start states, then over seeds"
set logscale y
set format y "10^{%L}"
set key outside right
plot for [i=1:words(episodes)] means using 2:(at(word(episodes,i)+0, 3)) with linespoints lw 2 lc i pt 7 \
       title "e, ep " . word(episodes,i), \
     for [i=1:words(episodes)] means using 2:(at(word(episodes,i)+0, 4)) with linespoints lw 2 dt 2 lc i pt 6 \
       title "u, ep " . word(episodes,i), \
     for [i=1:words(episodes)] means using 2:(at(word(episodes,i)+0, 5)) with lines lw 1 dt 3 lc i \
       title "w, ep " . word(episodes,i)
unset logscale y
set format y "% h"

set output outdir . "/calibration_spearman.png"
set title "Rank correlation of f's variance with the true error, by step (mean over seeds)"
set ylabel "Spearman rho(u_h, e_h)"
set yrange [-1:1]
plot for [i=1:words(episodes)] means using 2:(at(word(episodes,i)+0, 6)) with linespoints lw 2 lc i pt 7 \
       title "episode " . word(episodes,i), 0 with lines lc rgb "black" dt 2 notitle
set autoscale y

set output outdir . "/calibration_reliability.png"
set terminal pngcairo size 1200,560 enhanced font "sans,11"
set multiplot layout 1,2 title "Reliability: mean observed squared error against mean predicted variance (10 bins per snapshot; colour: episode)"
set logscale xy
set format x "10^{%L}"
set format y "10^{%L}"
set cblabel "episode"
set palette rgbformulae 33,13,10
set key top left
kind(k, c) = (strcol(3) eq k) ? column(c) : NaN
set title "f, per dimension (normalized by the replay variance)"
set xlabel "predicted variance"
set ylabel "observed squared error of the particle mean"
plot bins every ::1 using (kind("model", 5)):6:2 with points pt 7 ps 0.8 lc palette notitle, \
     x with lines lc rgb "black" dt 2 title "calibrated"
set title "V at the start states (raw units)"
set xlabel "predicted variance of V"
set ylabel "(E[V] - true greedy return)^2"
plot bins every ::1 using (kind("value", 5)):6:2 with points pt 5 ps 0.8 lc palette notitle, \
     x with lines lc rgb "black" dt 2 title "calibrated"
unset multiplot
set key outside right
unset logscale xy
set format x "% h"
set format y "% h"
set terminal pngcairo size 1000,640 enhanced font "sans,11"

set output outdir . "/calibration_horizons.png"
set title "Horizons: the adaptive test against the oracle (true error), all snapshots"
set xlabel "horizon (transitions kept)"
set ylabel "start states"
set style data histogram
set style histogram clustered gap 1
set style fill solid 0.6 border -1
set boxwidth 0.9
total = "< awk -F, 'NR > 1 { r[$2] += $3; o[$2] += $4 } END { for (h in r) print h \",\" r[h] \",\" o[h] }' " . horizons . " | sort -n"
plot total using 2:xtic(1) title "adaptive test", '' using 3 title "oracle"
