# silo figure: discharge
# made by: silo plot discharge /tmp/silo-hopper/cone.silo.h5 /tmp/silo-hopper/cone.liggghts.h5 /tmp/silo-hopper/flat.silo.h5 /tmp/silo-hopper/flat.liggghts.h5 --abscissa time --width double --no-hydrostatic -o /work/main/bench/figures/hopper_discharge --label 'cone 30 deg, built-in' --label 'cone 30 deg, LIGGGHTS' --label 'flat, built-in' --label 'flat, LIGGGHTS'
# To retouch: edit this file and run `gnuplot hopper_discharge.gp` in its folder; it reads hopper_discharge.dat and writes hopper_discharge.pdf and hopper_discharge.png.
# Size: 17.8 cm x 9.19 cm; font Helvetica 8 pt (set below, in one place).
if (!exists("datafile")) datafile = "hopper_discharge.dat"
if (!exists("outbase")) outbase = "hopper_discharge"
set encoding utf8
do for [fmt in "pdf png"] {
if (fmt eq "pdf") {
  set terminal pdfcairo enhanced color size 17.8cm,9.19cm font "Helvetica,8" linewidth 1
  set output outbase.".pdf"
} else {
  set terminal pngcairo enhanced size 1051,543 font "Helvetica,8" fontscale 2.08333 linewidth 2.08333
  set output outbase.".png"
}
reset
set linetype 1 lc rgb "#0072B2" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 2 lc rgb "#D55E00" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 3 lc rgb "#009E73" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 4 lc rgb "#CC79A7" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 5 lc rgb "#E69F00" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 6 lc rgb "#56B4E9" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 7 lc rgb "#000000" lw 1.5 pt 7 ps 0.5 dt 1
set linetype 8 lc rgb "#F0E442" lw 1.5 pt 7 ps 0.5 dt 1
set linetype cycle 8
set border lw 1
set tics scale 0.75 front
set mxtics
set mytics
set key samplen 2 spacing 1.1 noautotitle
set ylabel offset 1.2,0
set xlabel offset 0,0.35
set style fill solid 1 noborder
set multiplot
set xrange [0:7.33125]
set lmargin at screen 0.0955056; set rmargin at screen 0.983146; set bmargin at screen 0.508705; set tmargin at screen 0.85963
set format x ""
set ylabel "Q (grains/s)"
set yrange [0:816.5]
plot datafile index 0 using 1:2 with lines lt 1, \
     datafile index 1 using 1:2 with lines lt 2, \
     datafile index 2 using 1:2 with lines lt 3, \
     datafile index 3 using 1:2 with lines lt 4
set lmargin at screen 0.0955056; set rmargin at screen 0.983146; set bmargin at screen 0.141458; set tmargin at screen 0.492383
set format x "%g"
set xlabel "t (s)"
set ylabel "F_{b}/W(D_{silo})"
set yrange [0:1.81407]
set key at screen 0.0955056, screen 0.989119 left top Left reverse vertical maxrows 2 width 2
plot datafile index 0 using 1:4 with lines lt 1 title "cone 30 deg, built-in", \
     datafile index 1 using 1:4 with lines lt 2 title "cone 30 deg, LIGGGHTS", \
     datafile index 2 using 1:4 with lines lt 3 title "flat, built-in", \
     datafile index 3 using 1:4 with lines lt 4 title "flat, LIGGGHTS"
unset multiplot
set output
}
