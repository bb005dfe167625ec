set terminal pngcairo size 1000,600 font 'Sans,10'
set output 'fig8.png'
set datafile separator ','
set key outside right
set grid
set multiplot layout 2,1 title "Fig. 8: SISO CSTR regulation with 8 % measurement noise (faint: measured)"
set xlabel 't [s]'
set ylabel 'R [mol/L]'
plot 'fig8.csv' using 1:10 with lines lw 1 lc rgb '#C01f77b4' notitle, 'fig8.csv' using 1:11 with lines lw 1 lc rgb '#C02ca02c' notitle, 'fig8.csv' using 1:12 with lines lw 1 lc rgb '#C0d62728' notitle, 'fig8.csv' using 1:2 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:3 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:4 with lines lw 2 lc rgb '#2ca02c' title "raw-rule NMPC", '' using 1:5 with lines lw 2 lc rgb '#d62728' title "PID"
set ylabel 'T_i [K]'
plot 'fig8.csv' using 1:6 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig8.csv' using 1:7 with steps lw 1.5 lc rgb '#2ca02c' title "raw-rule NMPC", 'fig8.csv' using 1:8 with steps lw 1.5 lc rgb '#d62728' title "PID"
unset multiplot
