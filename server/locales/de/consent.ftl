# Die voreingestellte Einwilligungserklärung, für eine Studiendatei ohne
# `[[consent]]`: eine Nachricht pro Abschnitt (seine Überschrift), seine
# Absätze als `.p1`, `.p2`, ...

consent-voluntary = Teilnahme und Abbruch
    .p1 = Die Teilnahme ist freiwillig. Sie können jederzeit und ohne Angabe von Gründen aufhören, indem Sie einfach die Seite schließen.
    .p2 = Nach Ihrer Zustimmung hat jede Seite einen Link „Zurücktreten“: Er löscht sofort und endgültig alles, was diese Studie über Ihre Sitzung gespeichert hat.
consent-why = Warum wir diese Studie durchführen
    .p1 = Wir untersuchen, wie Menschen einer Computerfigur etwas beibringen, die von ihnen lernt, und welche Arten des Unterrichtens ihr helfen, schneller zu lernen.
consent-what = Was Sie tun werden
    .p1 = Sie lesen eine kurze Anleitung und bringen dann Sophie, einem kleinen Roboter in einer virtuellen Küche, mit Ihren Rückmeldungen bei, einen Kuchen zu backen. Wenn Sie meinen, dass sie es gelernt hat, versucht sie es allein. Danach beantworten Sie { $items } kurze Aussagen zu Ihrer Erfahrung. Das dauert etwa 15 bis 25 Minuten.
    .p2 = Wir zeichnen auf, was im Spiel geschieht (Sophies Handlungen, Ihre Rückmeldungen und wann sie geschahen), und Ihre Antworten. Wir zeichnen weder Ihre IP-Adresse noch Ihren Browser noch Ihren Namen auf.
consent-risks = Risiken und Unannehmlichkeiten
    .p1 = Es gibt keine Risiken über die der gewöhnlichen Computernutzung hinaus. Wenn Sie müde werden oder sich langweilen, machen Sie eine Pause oder hören Sie auf.
consent-benefits = Nutzen
    .p1 = Für Sie selbst gibt es keinen direkten Nutzen. Sie helfen uns zu verstehen, wie Menschen Maschinen etwas beibringen.
consent-compensation = Vergütung
    .p1 = Nach dem Fragebogen können Sie mit einer E-Mail-Adresse an einer Verlosung teilnehmen. Die Adresse wird für sich allein gespeichert, ohne Verbindung zu Ihrer Sitzung oder Ihren Antworten, nur verwendet, um die Gewinnerinnen und Gewinner zu benachrichtigen, und nach der Ziehung gelöscht.
consent-confidentiality = Vertraulichkeit
    .p1 = Ihre Daten werden unter einem zufälligen Code gespeichert, nie mit Ihrem Namen oder Ihrer E-Mail-Adresse. Ergebnisse werden nur als Zusammenfassungen über viele Teilnehmende veröffentlicht. Die anonymen Spiel- und Fragebogendaten können an andere Forschende weitergegeben werden.
consent-contact-section = Kontakt
    .p1 = Wenn Sie eine Frage zu dieser Studie haben, schreiben Sie bitte an den unten genannten Kontakt.
consent-rights = Ihre Rechte
    .p1 = Sie können ablehnen, jederzeit aufhören, Ihre Daten zurückziehen, solange die Studie läuft, und Fragen stellen. Mit „Ich stimme zu“ bestätigen Sie, dass Sie mindestens 18 Jahre alt sind, diese Seite gelesen haben und teilnehmen möchten.
