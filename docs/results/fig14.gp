set terminal pngcairo size 1000,1200 font 'Sans,10'
set output 'fig14.png'
set datafile separator ','
set key outside right
set grid
set multiplot layout 4,1 title "Fig. 14: column MIMO, x_F 0.3 -> 0.2, 2 % noise (faint: measured)"
set xlabel 't [min]'
set ylabel 'x_D [mol/mol]'
plot 'fig14.csv' using 1:13 with lines lw 1 lc rgb '#C01f77b4' notitle, 'fig14.csv' using 1:15 with lines lw 1 lc rgb '#C0ff7f0e' notitle, 'fig14.csv' using 1:2 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:4 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:6 with lines lw 2 lc rgb '#ff7f0e' title "PI"
set xlabel 't [min]'
set ylabel 'x_B [mol/mol]'
plot 'fig14.csv' using 1:14 with lines lw 1 lc rgb '#C01f77b4' notitle, 'fig14.csv' using 1:16 with lines lw 1 lc rgb '#C0ff7f0e' notitle, 'fig14.csv' using 1:3 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:5 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:7 with lines lw 2 lc rgb '#ff7f0e' title "PI"
set ylabel 'L [gmol/min]'
plot 'fig14.csv' using 1:8 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig14.csv' using 1:10 with steps lw 1.5 lc rgb '#ff7f0e' title "PI"
set ylabel 'V [gmol/min]'
plot 'fig14.csv' using 1:9 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig14.csv' using 1:11 with steps lw 1.5 lc rgb '#ff7f0e' title "PI"
unset multiplot
