set terminal pngcairo size 1000,1200 font 'Sans,10'
set output 'fig9.png'
set datafile separator ','
set key outside right
set grid
set multiplot layout 4,1 title "Fig. 9: MIMO jacketed CSTR, C_Af +5 %, 8 % noise (faint: measured)"
set xlabel 't [min]'
set ylabel 'C_A [mol/L]'
plot 'fig9.csv' using 1:14 with lines lw 1 lc rgb '#C01f77b4' notitle, 'fig9.csv' using 1:16 with lines lw 1 lc rgb '#C0d62728' notitle, 'fig9.csv' using 1:2 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:4 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:6 with lines lw 2 lc rgb '#d62728' title "PID"
set xlabel 't [min]'
set ylabel 'T [K]'
plot 'fig9.csv' using 1:15 with lines lw 1 lc rgb '#C01f77b4' notitle, 'fig9.csv' using 1:17 with lines lw 1 lc rgb '#C0d62728' notitle, 'fig9.csv' using 1:3 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:5 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:7 with lines lw 2 lc rgb '#d62728' title "PID"
set ylabel 'q [L/min]'
plot 'fig9.csv' using 1:8 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig9.csv' using 1:10 with steps lw 1.5 lc rgb '#d62728' title "PID"
set ylabel 'q_c [L/min]'
plot 'fig9.csv' using 1:9 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig9.csv' using 1:11 with steps lw 1.5 lc rgb '#d62728' title "PID"
unset multiplot
