set terminal pngcairo size 1000,600 font 'Sans,10'
set output 'fig11.png'
set datafile separator ','
set key outside right
set grid
set multiplot layout 2,1 title "Fig. 11: column SISO regulation, x_F 0.3 -> 0.2"
set xlabel 't [min]'
set ylabel 'x_D [mol/mol]'
plot 'fig11.csv' using 1:2 with lines dt 2 lc rgb 'black' title 'set point', '' using 1:3 with lines lw 2 lc rgb '#1f77b4' title "fractal NMPC", '' using 1:4 with lines lw 2 lc rgb '#ff7f0e' title "PI"
set ylabel 'L [gmol/min]'
plot 'fig11.csv' using 1:5 with steps lw 1.5 lc rgb '#1f77b4' title "fractal NMPC", 'fig11.csv' using 1:6 with steps lw 1.5 lc rgb '#ff7f0e' title "PI"
unset multiplot
