<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="30516">
	<ExternalLoads name="Ex2">
		<objects>
			<ExternalForce name="externalforce_right">
				
				<applied_to_body>calcn_r</applied_to_body>
				
				<force_expressed_in_body>ground</force_expressed_in_body>
				
				<point_expressed_in_body>ground</point_expressed_in_body>
				
				<force_identifier>ground_force_v</force_identifier>
				
				<point_identifier>ground_force_p</point_identifier>
				
				<torque_identifier>ground_torque_</torque_identifier>
				
				<data_source_name>grf.mot</data_source_name>
			</ExternalForce>
			<ExternalForce name="externalforce_left">
				
				<applied_to_body>calcn_l</applied_to_body>
				
				<force_expressed_in_body>ground</force_expressed_in_body>
				
				<point_expressed_in_body>ground</point_expressed_in_body>
				
				<force_identifier>1_ground_force_v</force_identifier>
				
				<point_identifier>1_ground_force_p</point_identifier>
				
				<torque_identifier>1_ground_torque_</torque_identifier>
				
				<data_source_name>grf.mot</data_source_name>
			</ExternalForce>
		</objects>
		<groups />
		
		<datafile>grf.mot</datafile>
	</ExternalLoads>
</OpenSimDocument>
