set terminal pngcairo size 900,600 font 'Sans,10'
set output 'fig5.png'
set datafile separator ','
set key top left
set grid
set title 'Fig. 5: ln N(M) against ln M (eq. 12), SISO CSTR, tau outputs mode'
set xlabel 'ln M'
set ylabel 'ln N (rules removed, magnification <= M)'
plot 'fig5.csv' using ($1==1000 && strcol(2) eq 'overall' ? $3 : 1/0):4 with points pt 7 title '1000 rules, all patterns', '' using ($1==1000 && strcol(2) eq 'pattern' ? $3 : 1/0):4 with points pt 6 title '1000 rules, one pattern', 'fig5.csv' using ($1==10000 && strcol(2) eq 'overall' ? $3 : 1/0):4 with points pt 9 title '10000 rules, all patterns', '' using ($1==10000 && strcol(2) eq 'pattern' ? $3 : 1/0):4 with points pt 8 title '10000 rules, one pattern'
