//! Fourier-domain machinery: cached FFT plans, windows, labels, correlation, filters, peaks.
